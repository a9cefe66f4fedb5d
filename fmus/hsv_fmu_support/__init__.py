"""Shared plumbing of the hsv-cosim FMUs, shipped inside every FMU's ``resources/``.

* :mod:`~hsv_fmu_support.table` -- the declarative interface tables (:class:`VarSpec`);
* :mod:`~hsv_fmu_support.slave` -- :class:`HsvSlave`, the base class: variable registration,
  FMI phases, stepping contract, complete FMU state, fast get/set, logging helpers;
* :mod:`~hsv_fmu_support.state` -- deep JSON-able snapshots;
* :mod:`~hsv_fmu_support.units` -- units from the name suffix;
* :mod:`~hsv_fmu_support.stop_codes` -- the plants' ``stop_code`` table;
* :mod:`~hsv_fmu_support.plant` -- the interface and adapter logic of the two plants;
* :mod:`~hsv_fmu_support.model_description` -- the post-build patch of ``modelDescription.xml``
  (used by ``fmus/build.py``, not at run time);
* :mod:`~hsv_fmu_support.runtime` -- the FMU's run-time environment: a stable, content-addressed
  home for ``hsv_components``, the model kernels compiled at the build and shipped in
  ``resources/kernel_cache`` (used as a read-only kernel cache), and the check that the
  packages shared by all FMUs of a process come from the same build.

The package name is unique on purpose: all PythonFMU FMUs loaded into one process share one
interpreter and one ``sys.modules``, so the first FMU's copy of a package is the one every
FMU uses.  All hsv-cosim FMUs are built together from the same sources (``fmus/build.py``).
Nothing here may import ``fmpy`` (the importer's business) or hold physics (that is
``hsv_components``).
"""
__version__ = "1.0.0"

from pathlib import Path as _Path

from .runtime import use_stable_library_copy as _use_stable_library_copy

# Inside an FMU this package sits in resources/; there the library is moved to its stable home
# before anything imports it (a no-op in the source tree, which has no build manifest).
_use_stable_library_copy(_Path(__file__).resolve().parent.parent)
