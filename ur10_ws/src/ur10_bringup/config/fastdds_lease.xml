<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS participant defaults of this project's processes (scripts/env.sh exports this file
  as FASTRTPS_DEFAULT_PROFILES_FILE unless one is set): a 3 s lease, announced twice a second.
  A process killed with SIGKILL cannot say goodbye; the others drop its endpoints when its
  lease expires. With Fast DDS's default (20 s) a node restarted after a SIGKILL would see its
  dead predecessor as a second writer on its loop topic for that long (docs/security.md).
  Only the lease is changed; every other setting stays Fast DDS's and the rmw's.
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
</profiles>
