"""The road to the real set-up (issue 15, ``docs/bridge.md``): the strategies over ROS 2
message types on Cyclone DDS. ``fourarm control`` (:mod:`.controller`) drives whatever
publishes the devices' topics; ``fourarm serve`` (:mod:`.standin`) is the digital twin with a
virtual participant behind those topics; ``fourarm run --bridge`` (:mod:`.launch`) runs both;
trials as MCAP files with ROS 2 schemas (:mod:`.mcap_log`)."""
