"""The closed loop composed once from the laws: state layout, ideal and realistic loops."""
