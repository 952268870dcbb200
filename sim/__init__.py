"""sim: scene + handheld trajectory -> Sionna-RT paths -> FMCW IF samples -> Capture (docs/ARCHITECTURE.md).

Only this package imports Sionna, Mitsuba and Dr.Jit. ``sim._llvm`` runs first so that Dr.Jit finds a
working libLLVM (>= 17) before anything imports it.

Modules: ``sim.fmcw`` (paths -> IF samples, torch), ``sim.trajectory`` (handheld poses, numpy),
``sim.raytrace`` (Sionna RT, one pose per solver call), ``sim.hidden`` (scatter behind walls),
``sim.simulate`` (everything -> Capture). Rooms are ``scenes.Room`` (``scenes.load(DIR)`` reads a scene
folder: there is one reader).
"""

from sim import _llvm  # noqa: F401  (must precede any mitsuba/drjit import)
