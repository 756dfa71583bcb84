%YAML:1.0
---
names:
   - FC1
   - FC2
R_FC1: !!opencv-matrix
   rows: 3
   cols: 1
   dt: d
   data: [ 0., 0., 0. ]
Rot_FC1: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 1., 0., 0., 0., 1., 0., 0., 0., 1. ]
T_FC1: !!opencv-matrix
   rows: 3
   cols: 1
   dt: d
   data: [ 0., 0., 0. ]
R_FC2: !!opencv-matrix
   rows: 3
   cols: 1
   dt: d
   data: [ -0.01975900373839137, -1.4853901022226454,
       -0.22901795375929199 ]
Rot_FC2: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 0.067834361316687325, 0.16412932622961465,
       -0.9841036854397861, -0.13990540001516902, 0.97819436031452955,
       0.15350007327504422, 0.98783853866477211, 0.12726884033517813,
       0.089317768715895599 ]
T_FC2: !!opencv-matrix
   rows: 3
   cols: 1
   dt: d
   data: [ 1335.7204999999999, -177.95070000000001, 1135.2378000000001 ]
