"""swarmlift, the pure core: no ROS, no rclpy (tested).

physics (Eq. 29-38), sensing, world (one control period of the simulated world), controller
(the law, Eq. 5, 40-45, 56, 64-66), scenario (files, validation, the failure schedule),
trajectory (the trajectory log and its files), attitude (azimuth, elevation, quaternions) and
metrics (the run summary).
"""
