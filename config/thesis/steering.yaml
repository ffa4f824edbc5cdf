# Steering controller (thesis ch. 16) with the thesis' own values. Frame {xx0}: x down,
# y backward, z left; legs in the order lf, rf, lr, rr.
steering:
  ros__parameters:
    # eq. 16.7a-d: P_M,opp (theta1 = -pi/7, theta2 = -+pi/5 in under the body)
    p_m_opp: [0.1256, -0.0450, -0.0895,  0.1256, -0.0450, 0.0895,  0.1256, -0.0450, 0.0895,  0.1256, -0.0450, -0.0895]
    # eq. 16.13a-d: z of P_M,sid (x by eq. 16.12 from theta_D, y as P_M,opp)
    p_m_sid_z: [0.1030, -0.1030, 0.1030, -0.1030]
    t_s: 0.1                  # ch. 18: 10 Hz
    heading_gain: 0.0         # the thesis has no heading feedback
    heading_integral_gain: 0.0
    check_reach: false        # the thesis hands unreachable targets to the IK (Fig. 18.4-18.6)
    theta_level: 0.01         # body "parallel with the floor" (Table 5.1 shift 11); not given by the thesis
