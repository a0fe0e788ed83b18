//! CAD paths (paper Fig. 2): segments of length r_i, turn theta_i, height z_i, speed and
//! process flag; validation, the closedness check in the plane, and reversal (eq 7).
