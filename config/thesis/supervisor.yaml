# Supervisor (thesis ch. 5, 17) with the thesis' own values.
supervisor:
  ros__parameters:
    t_s: 0.1                  # ch. 18: 10 Hz
    walk: true                # shift 1 at once
    v_d: 0.15283              # 0.0917 m / 0.6 s (eq. 15.7, eq. 18.1 corrected: DIGEST erratum 1)
    touchdown_rule: position  # ch. 17: |P_B - P_m| < E_d for all feet
    e_d_resolution: 0.0061    # eq. 17.1, DX-113 resolution (ch. 3)
    e_d_leg_length: 0.1632    # eq. 17.1: 0.0866 + 0.0656 + 0.011
    p_m_window_ticks: 1          # position rule on one P_m sample (launch/walk.py --noise-joint: 5)
    p_m_noise_rad: 0.0           # rad; --noise-joint A sets A (E_d widened, docs/robustness.md)
    load_threshold: 1.0       # unused by the position rule
    # theta_D by eq. 16.10-16.11: LF moved in under the body (eq. 16.7a), RF and LR at the
    # stand end (eq. 16.9b, c)
    theta_d_moved_foot: [0.1256, -0.0450, -0.0895]
    theta_d_support_front: [0.1180, 0.0200, -0.0152]
    theta_d_support_rear: [0.1180, 0.0200, 0.0152]
