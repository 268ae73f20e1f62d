"""MoE-GUIDE for Ray RLlib."""
