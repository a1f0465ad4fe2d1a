<?xml version="1.0"?>
<package format="3">
  <name>rope_models</name>
  <version>0.1.0</version>
  <description>
    The trained checkpoints the stack ships (small CPU presets) with their cards. A data package:
    nodes and tools find a shipped model by this package's path (rope_common.node_params
    .shipped_model), never by a path relative to a source file. Linked into the workspace as
    catkin_ws/src/rope_models.
  </description>
  <maintainer email="dev@rope-stack.invalid">Rope stack developers</maintainer>
  <license>BSD-3-Clause</license>
  <buildtool_depend>catkin</buildtool_depend>
</package>
