"""System identification: the rope parameters under which panda_bullet_sim reproduces recorded
motion (``identify_sim_params``). ``cem`` is the optimiser, ``motion`` reads recordings (dynamics
HDF5 files and trial rosbags), ``replay`` runs the simulator on them."""
