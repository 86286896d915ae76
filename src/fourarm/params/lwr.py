"""The KUKA LWR IV+'s joint limits (reference-data §3): facts of the arm that the strategies'
safety layer and the digital twin both use, held below both."""

JOINT_LIMITS_DEG = (170, 120, 170, 120, 170, 120, 170)
TORQUE_LIMITS_NM = (176, 176, 100, 100, 100, 38, 38)
VELOCITY_LIMITS_DEG_S = (110, 110, 128, 128, 204, 184, 184)
