//! Camera-space manipulation: the orthographic camera-space model (eq 1, 2), view-parameter
//! estimation, blob detection, the camera-space region (Fig. 5), matching across cameras,
//! location (eq 3), start selection (Fig. 6) and marker identification.
