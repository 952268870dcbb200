"""Test support, shipped so that tests and benchmarks share one copy; not part of the library.

- :mod:`millipcd.testing.fake_board`: a stand-in IWR6843ISK on pseudo-terminals (also for trying
  ``millipcd hw record`` without a board).
- :mod:`millipcd.testing.fake_dca1000`: a stand-in DCA1000 configuration port and a data-port sender
  paced on what the recorder received.

Like ``millipcd.cli`` and ``millipcd.workflows`` it may import scenes/, sim/ and hardware/; the library
modules never import it (pyproject's import-linter contracts). Nothing is imported here.
"""
