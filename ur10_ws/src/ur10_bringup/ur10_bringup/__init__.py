"""ur10_bringup: scenario files, the composed loop (loop_container), graph scripts."""
