%YAML:1.0
---
camera_name: FC1
image_width: 1280
image_height: 720
K: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 1717.75, 0., 622.75, 0., 1537.8499999999999,
       394.49000000000001, 0., 0., 1. ]
D: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ -0.37890000000000001, 0.20039999999999999, 0., 0., 0. ]
R: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 1., 0., 0., 0., 1., 0., 0., 0., 1. ]
T: !!opencv-matrix
   rows: 3
   cols: 1
   dt: d
   data: [ 0., 0., 0. ]
