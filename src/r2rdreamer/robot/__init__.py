"""Robot descriptions and (later) kinematics: URDF in, links, FK/IK and surface samples out."""
