"""The hsv-cosim FMUs: their slave scripts, the shared plumbing and the build.

An installed package (with ``hsv_components`` and ``orchestration``), so that an installed
``hsv-cosim`` builds its FMUs (``fmus.build.build_all``, ``hsv-cosim build-fmus``):

* ``hsv_*_fmu.py``: the slave scripts, one FMU each (PythonFMU slaves; inside an FMU they
  import ``hsv_fmu_support`` as a top-level package from the FMU's ``resources/``);
* :mod:`fmus.hsv_fmu_support`: the plumbing every FMU ships (base slave, interface tables,
  model-description patch, run-time environment);
* :mod:`fmus.build`: builds and caches the FMUs, by default in the per-user cache folder
  (:func:`fmus.build.default_fmu_dir`);
* :mod:`fmus.native_build` and ``native/hsv_fmi2.c``: the FMUs' FMI library.
"""
