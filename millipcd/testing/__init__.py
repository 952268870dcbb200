"""Test support, shipped so that tests and benchmarks share one copy; not part of the library.

- :mod:`millipcd.testing.fake_board`: a stand-in IWR6843ISK on pseudo-terminals (also for trying
  ``millipcd hw record`` without a board).
- :mod:`millipcd.testing.fake_dca1000`: a stand-in DCA1000 configuration port and a data-port sender
  paced on what the recorder received.
- :mod:`millipcd.testing.synthetic`: analytic FMCW returns of point reflectors (numpy only).
- :mod:`millipcd.testing.reference_imaging`: the paper's Algorithm 1 transcribed, the reference that
  ``millipcd.imaging.Backprojector`` is tested and benchmarked against.
- :mod:`millipcd.testing.reference_fmcw`: the first per-path frame synthesis of ``sim.fmcw``, the reference
  that the faster ``Synthesizer.clean_frame`` is tested and benchmarked against.
- :mod:`millipcd.testing.rooms`: minimal scene folders from trimesh meshes (a lone plate, a box room).
- :mod:`millipcd.testing.models`: networks small enough for quick tests (``tiny_millipcd``).
- :mod:`millipcd.testing.browser`: load a viewer page in headless Chromium and report what it drew.

Like ``millipcd.cli`` and ``millipcd.workflows`` it may import scenes/, sim/ and hardware/; the library
modules never import it (pyproject's import-linter contracts). Nothing is imported here.
"""
