"""The project's FMUs: sources (one script per FMU) and the build that packs them.

- ``quadrotor_attitude.py``  QuadrotorAttitude plant
- ``astftsmc_controller.py`` ASTFTSMC controller with its observer
- ``disturbance.py``         Disturbance generator
- ``attitude_reference.py``  AttitudeReference generator
- :mod:`fmus.build`             staging, pythonfmu build, validation
- :mod:`fmus.model_description` units, dependencies and initial unknowns in the XML
- :mod:`fmus.documentation`     the FMU's documentation/index.html
"""
