"""The examination itself (beyond seed 000): what a palpation bag says about the phantom.

- :mod:`.config`: the ``examine`` section of ``config/examination.yaml``.
- :mod:`.record`: a bag's tactile readings with the pad pose at each (any rosbag2 MCAP with the topics).
- :mod:`.grid`: cells over the phantom's top face and the taxel footprints rasterised onto them.
- :mod:`.coverage`: the share of the top face the pad touched.
- :mod:`.inclusion_map`: local stiffness (normal force per unit indentation), its contrast to the
  surroundings, and the estimated inclusion centres.
- :mod:`.stiffness_map`: the Bayesian (Gaussian-process) map of the modulus ratio, fed reading by reading,
  the same offline and live, and its inclusions with diameter and depth (:mod:`.inclusion_model`: the
  forward model's profile of an inclusion and the least-squares fit of it).
- :mod:`.report`: one call from a bag to the figures ``palpation examine`` prints; :mod:`.plots` the PNGs.

No rclpy here: bags are read with :mod:`palpation_ros.bags`.
"""
