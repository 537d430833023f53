"""SB3-aware pieces shared by the algorithms: Fisher losses, the one K-FAC update, the KL-adaptive learning rate."""
