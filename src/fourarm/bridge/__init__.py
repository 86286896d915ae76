"""The road to the real set-up: ROS 2 message types over DDS and MCAP recordings
(issue 15, in progress)."""
