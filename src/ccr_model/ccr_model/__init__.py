"""Closed-chain GVS model of the CCR (pure numpy/scipy; never imports rclpy)."""
