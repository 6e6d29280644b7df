%YAML 1.2
---
image_width: 640
image_height: 480
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 579.82887325751176, 0., 319.29678960304562, 0.,
       579.8507796329809, 239.51323847918403, 0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ -0.12553731205781893, 0.093778093690648864,
       0.00046820304857276402, -0.00045510491495684554,
       -0.089229874193439168 ]
reprojection_rms_px: 0.054790910099944495
