"""Studies built on the core: the paper's reproduction, the robot zoo, the practical SMNN and sweeps.

Each is a package: :mod:`~smnn_pin.studies.paper`, :mod:`~smnn_pin.studies.zoo`,
:mod:`~smnn_pin.studies.practical` and :mod:`~smnn_pin.studies.sweep`. The core
(robot, plant, controllers, simulate, metrics) never imports from here.
"""
