<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS defaults of this project's processes (scripts/env.sh exports this file as
  FASTRTPS_DEFAULT_PROFILES_FILE unless one is set). Two settings differ from Fast DDS's own;
  every other one stays Fast DDS's and the rmw's.
  - A 3 s participant lease, announced twice a second. A process killed with SIGKILL cannot
    say goodbye; the others drop its endpoints when its lease expires. With Fast DDS's default
    (20 s) a node restarted after a SIGKILL would see its dead predecessor as a second writer
    on its loop topic for that long (docs/security.md).
  - A reliable writer's heartbeat every 0.1 s (Fast DDS: 3 s). A reader acknowledges samples
    only in answer to a heartbeat, so a writer that waits for its samples to be acknowledged
    (planner_node before it exits, so that a recorder holds the last desired pose) knows
    within 0.1 s instead of 3 s; a lost sample is also repaired that much sooner.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="ur10_participant" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <leaseDuration><sec>3</sec></leaseDuration>
          <leaseAnnouncement><sec>0</sec><nanosec>500000000</nanosec></leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
  <data_writer profile_name="ur10_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod><sec>0</sec><nanosec>100000000</nanosec></heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
