"""The thin ROS layer of swarmlift.

Message conversion (convert) and types (msgtypes), the tick path's wire format (wire) and wait
(waitset), QoS profiles and the lean node (qos), the 3D scene (scene), process lifetime
(process), the diagnostics names several nodes share (diagnostics), and shipped data through
the ament index (share, scenarios).
"""
