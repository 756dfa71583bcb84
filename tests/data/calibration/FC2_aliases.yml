%YAML:1.0
---
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 1699.26, 0., 653.08000000000004, 0., 1521.3299999999999,
       388.13999999999999, 0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 5
   cols: 1
   dt: d
   data: [ -0.38150000000000001, 0.21909999999999999, 0., 0., 0. ]
rvec: !!opencv-matrix
   rows: 3
   cols: 1
   dt: d
   data: [ -0.01975900373839137, -1.4853901022226454,
       -0.22901795375929199 ]
tvec: !!opencv-matrix
   rows: 1
   cols: 3
   dt: d
   data: [ 1335.7204999999999, -177.95070000000001, 1135.2378000000001 ]
image_size: !!opencv-matrix
   rows: 1
   cols: 2
   dt: d
   data: [ 1280., 720. ]
