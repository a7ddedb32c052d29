"""The state the law is given, from mocap poses and the commands sent (pure functions).

Data path: mocap -> **estimation** -> control. ``kalman`` estimates the velocity from mocap
positions (a constant-acceleration Kalman filter with an innovation gate); ``actuator_model``
runs the vehicle's identified response on the commands sent; ``prediction`` integrates the
nominal model (4a)-(4c) from the pose's capture time to the control time (``predict``,
``predict_batch``); ``command_history`` keeps a flight's commands in a preallocated ring and
predicts on it in one compiled call (``compiled_prediction``, built and cached as the control
kernel is: :mod:`gcs_hybrid.control.kernel_cache`).
"""
