# The recorder node (nbt_tools.recorder): NBT defaults.
recorder:
  ros__parameters:
    compression: zstd
    flush_interval_s: 1.0
    queue_depth: 1000
    batch_period_s: 0.02
    niceness: 0
    urdf_path: urdf/nbt.urdf
