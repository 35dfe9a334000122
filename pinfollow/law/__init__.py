"""The paper's law: eq. 1-6 on a Pinocchio model, in NumPy.

:mod:`.partition` (the leader and follower joints, eq. 1's split of J), :mod:`.task`
(the task position and ``v_L = −γ (x − x_d)``, eq. 2), :mod:`.posture` (``q̂̇``, eq. 3),
:mod:`.inverse` (the weighted pseudo-inverse and null space, eq. 4-5), :mod:`.kinematics`
(``x`` and ``J = [J_L J_F]`` at a configuration), :mod:`.limits` (joint limits of a
command) and :mod:`.reach` (a bound on the reachable workspace).

Layer: imports :mod:`pinfollow.errors`, :mod:`pinfollow.fast` and :mod:`pinfollow.models`;
nothing of YAML, files or the viewer.
"""
