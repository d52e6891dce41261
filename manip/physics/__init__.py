"""The plants and what is measured of them: MJCF loading and N copies in one MjModel (`plant`),
payloads and the paper's objects (`payloads`), the arm's kinematics, Psi and inverse dynamics
(`twolink`, `dynamics`), desired trajectories, fixed feedback, sensors and their compiled measurement model
(`sensors`, `measure`), the retina, stepping
from compiled code (`stepping`) and `manip verify`. Imports nothing of manip but manip.errors
and manip.paper."""
