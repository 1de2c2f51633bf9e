"""The crane as a robot model: TF frame tree and URDF, from the parameters and a load case.

No ROS here: ``frames`` gives the tree and its transforms as numpy arrays,
``urdf`` the URDF text. The nodes and the bag writer turn them into messages.
"""
