"""swarmlift_ros, the thin ROS layer: message conversion (convert), QoS profiles and the lean
node (qos), the isolation guard (isolation), process lifetime (process), the diagnostics names
several nodes share (diagnostics) and shipped scenarios through the ament index (scenarios).
"""
