# A timeline (docs/motion_programs.md, "Timelines"): what a client would do over the action,
# at set times (s after the planner's first joint state), so that a run is repeatable and a
# lockstep graph equals the offline run. The scenario timeline_replace_cancel_scale.yaml
# starts program timeline_line.yaml at 0.5 s; then:
events:
  - {t: 1.5, speed_scaling: 0.5}    # slow down to half speed while it moves
  - {t: 2.5, send: package://ur10_bringup/config/programs/timeline_detour.yaml, mode: replace}
  - {t: 3.0, speed_scaling: 1.0}    # full speed again, during the replacement
  - {t: 4.0, send: package://ur10_bringup/config/programs/timeline_back.yaml, mode: queue}
  - {t: 5.2, cancel: true}          # stop on the path, half way back
  - {t: 6.5, send: package://ur10_bringup/config/programs/timeline_home.yaml}
