"""The plants and what is measured of them: MJCF loading and N copies in one MjModel (`plant`),
payloads with or without shape and the paper's objects (`payloads`), the arm's kinematics, Psi
(a rigid payload's too) and inverse dynamics (`twolink`, `dynamics`), the feedforward's parts a
desired trajectory implies (`feedforward`), desired trajectories, fixed feedback, sensors and their
compiled measurement model (`sensors`, `measure`), the retina, stepping from compiled code
(`stepping`) and `manip verify`. Imports nothing of manip but manip.errors and manip.paper."""
