"""HRP-2-like robot model from published figures: URDF, Pinocchio and MuJoCo loaders."""
