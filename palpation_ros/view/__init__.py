"""The live 3D view in the browser (``palpation view``), on rerun-sdk, without rclpy.

- :mod:`.scene`: what the view draws, as Rerun entities on the ``ros_time`` timeline: both arms as
  their URDF meshes posed by joint positions, the phantom's cloud and inclusions, the contact and
  feedback forces as arrows, the taxel map as an image, and the time plots.
- :mod:`.feed`: the graph's messages (rclpy's or mcap-ros2-support's decoded ones: the same fields)
  turned into scene calls, at the view's rates; the live node and the bag player share it.
- :mod:`.blueprint`: the layout the browser opens with.
- :mod:`.server`: Rerun's own web viewer and gRPC server, run as the ``rerun`` process of the wheel,
  listening on 127.0.0.1 unless told otherwise.
- :mod:`.bag`: a recorded bag played into the same view, on the bag's own time.
"""
