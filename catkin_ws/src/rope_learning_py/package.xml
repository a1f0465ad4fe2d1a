<?xml version="1.0"?>
<package format="3">
  <name>rope_learning_py</name>
  <version>0.1.0</version>
  <description>
    Perception CNN (coarse-to-fine, spatial transformers), the image loss in torch,
    self-supervised finetuning and bi-directional LSTM rope dynamics: library, CLIs, rospy nodes.
  </description>
  <maintainer email="dev@rope-stack.invalid">Rope stack developers</maintainer>
  <license>BSD-3-Clause</license>

  <buildtool_depend>catkin</buildtool_depend>
  <depend>rospy</depend>
  <depend>rope_msgs</depend>
  <depend>rope_common</depend>
  <depend>sensor_msgs</depend>
  <depend>cv_bridge</depend>
  <exec_depend>rope_models</exec_depend>  <!-- the shipped checkpoints the nodes load -->
  <exec_depend>rope_estimator_cpp</exec_depend>  <!-- refine_image, run by refine_client -->
  <exec_depend>panda_bullet_sim</exec_depend>  <!-- bench_dynamics times the simulator beside the network; identify_sim_params runs replay_motion -->
  <!-- torch, h5py, tqdm, matplotlib: the project's .venv (requirements.txt), not rosdep. -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <test_depend>rostest</test_depend>
  <test_depend>python3-pytest</test_depend>
</package>
