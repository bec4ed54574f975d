"""UR5 robot math (paper section 3.2): D-H forward kinematics (``dh``), geometric inverse
kinematics (``ik``), Pinocchio dynamics (``dynamics``) and quintic / Ruckig joint trajectories
(``trajectory``). Pure math: no devices, no simulator."""
