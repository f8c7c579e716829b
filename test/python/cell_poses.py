"""Joint configurations of the default cell that several tests meet in: where the left arm reaches into the shared
middle, and where the right arm then collides with it."""
import numpy as np

# The left arm's tool in front of the right arm's home side.
L_FRONT = np.array([1.2200879940265312, -1.7896381958558527, 1.6986844222984625, 0.09095377355738998, 1.2, 0.0])
# The right arm's configuration there: it collides with the left arm at L_FRONT, not at home.
R_INTO_L_FRONT = np.array([-0.6259, -2.8072, 0.1896, -1.1279, -1.7967, 1.0354])


def arm_home(cell, arm):
    """`arm`'s home joints."""
    return cell.home[cell.arm_slice(arm)]
