# screw_calib calibration (schema version 1). Screws in reference_frame (the IMU frame at
# home); T(q) = exp([S_1](q_1 - home_1)) ... exp([S_n](q_n - home_n)), S_i = (axis,
# point x axis). Units: m, rad.
screw_calib:
  version: 1
  reference_frame: imu_home
  imu_frame: imu_link
  joints:
  - name: joint_1
    type: revolute
    axis: [0.11715544770189427, 0.9164496803421207, 0.38261545247754114]
    point: [-0.21214747114981392, 0.1324140465050226, -0.2522025130091098]
    home: 0.0
  - name: joint_2
    type: revolute
    axis: [0.7692450521366152, 0.15993255040055196, -0.6186142813463903]
    point: [-0.2815823615745582, -0.3287361639021249, -0.4351361739112615]
    home: 0.63
  - name: joint_3
    type: revolute
    axis: [0.7692450521366152, 0.15993255040055196, -0.6186142813463903]
    point: [-0.5266700456824198, 0.13867485102545146, -0.6190605611550907]
    home: 1.2109
  - name: joint_4
    type: revolute
    axis: [0.5740871264923334, -0.5980376377300212, 0.5592628675802389]
    point: [-0.053483835544592497, -0.17765173908896176, -0.13506715589511487]
    home: 0.0
  - name: joint_5
    type: revolute
    axis: [0.7692450521366152, 0.15993255040055196, -0.6186142813463903]
    point: [-0.1748826445180318, -0.06464603668173725, -0.23417922748980793]
    home: 2.2
  - name: joint_6
    type: revolute
    axis: [0.5646424733950355, 0.28300577276742545, 0.7752977555872642]
    point: [0.004489028767638474, 0.022098542772223576, -0.011335917610300335]
    home: 0.0
  metadata:
    source: 'benchmarks/make_sample_bag.py: simulator truth'
