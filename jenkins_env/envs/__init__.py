"""The Gymnasium envs ``JenkinsReach-v0`` and ``JenkinsTrack-v0`` and what they are made of.

``config`` (the validated keywords), ``task`` (centre-out, tracking, given paths),
``intention`` (the simulated user), ``plant`` (the arms: MuJoCo or Dynamixel), ``loop`` (one
closed loop without the encoder), ``reach`` / ``track`` (the envs), ``vector`` (the native
vector env), ``dm_env_adapter``, ``rerun_logging`` and ``registration``. Kept import-free:
``import jenkins_env`` registers the envs without loading MuJoCo or torch.
"""
