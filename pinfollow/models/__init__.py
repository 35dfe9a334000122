"""Models: URDFs, MJCF and OpenSim models into Pinocchio, by path or by name, with attachments and checks.

:mod:`.robot` loads a model (:func:`~pinfollow.models.robot.load_robot`: locked joints,
base placement, attached devices, unique frame names); :mod:`.catalog` lists the models a
config can name; :mod:`.bundled` finds the package's own models and configs;
:mod:`.urdf_xml` and :mod:`.urdf_check` read and check a URDF before Pinocchio does;
:mod:`.meshes` resolves mesh files inside the model's package; :mod:`.placement` and
:mod:`.attach` place a base and fix devices to frames; :mod:`.mjcf` and :mod:`.osim` read
MuJoCo and OpenSim models (the ``biomech`` and ``opensim`` extras), whose coupled joints
:mod:`.coupling` makes mimic joints (``q = q0 + C q_r``).

Layer: imports :mod:`pinfollow.errors` and :mod:`pinfollow.files` only; it knows nothing of
the control law.
"""
