"""The networks shared by path learning and heart prediction (no rclpy import).

- :mod:`.tcn`: the one temporal convolutional network, in either paper's block shape;
- :mod:`.stream`: its step-at-a-time inference (numpy), for the path rollout and the heart predictor;
- :mod:`.recurrent`: the one recurrent network (LSTM, GRU or plain RNN, an optional output layer);
- :mod:`.training`: the one training loop (Adam, optional early stop on a validation loss).
"""
