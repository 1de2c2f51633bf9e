<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS profile of crane_twin's node processes. `crane-twin run` gives it to
  its nodes through FASTRTPS_DEFAULT_PROFILES_FILE unless that variable (or
  FASTDDS_DEFAULT_PROFILES_FILE) is already set; `ros2 run` users export it
  themselves (docs/ros.md, "Fast DDS profile"). rmw_fastrtps applies each
  topic's ROS QoS on top, so only what ROS QoS does not set is taken from here.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <!-- Participants announce themselves every 0.25 s instead of 3 s, and ten
       times at 50 ms at the start: nodes find each other within ~0.1 s. -->
  <participant profile_name="crane_twin_fast_discovery" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <initialAnnouncements><count>10</count><period><nanosec>50000000</nanosec></period></initialAnnouncements>
          <leaseAnnouncement><sec>0</sec><nanosec>250000000</nanosec></leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
  <!-- Reliable writers send a heartbeat every 0.1 s instead of 3 s. Readers
       acknowledge only when asked by a heartbeat, and a keep-all writer keeps
       each sample until it is acknowledged: with 3 s, the simulator's writers
       held 3 s of samples, and every 3 s its receive thread (SCHED_FIFO in
       real time) spent ~10 ms at once on the acknowledgements, while a
       controller on that core received nothing (docs/ros.md, issue 15). -->
  <data_writer profile_name="crane_twin_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod><sec>0</sec><nanosec>100000000</nanosec></heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
