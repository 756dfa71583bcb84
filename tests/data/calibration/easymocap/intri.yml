%YAML:1.0
---
names:
   - FC1
   - FC2
K_FC1: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 1717.75, 0., 622.75, 0., 1537.8499999999999,
       394.49000000000001, 0., 0., 1. ]
dist_FC1: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ -0.37890000000000001, 0.20039999999999999, 0., 0., 0. ]
W_FC1: 1280
H_FC1: 720
K_FC2: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 1699.26, 0., 653.08000000000004, 0., 1521.3299999999999,
       388.13999999999999, 0., 0., 1. ]
dist_FC2: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ -0.38150000000000001, 0.21909999999999999, 0., 0., 0. ]
W_FC2: 1280
H_FC2: 720
