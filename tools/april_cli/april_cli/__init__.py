"""The ``april`` command: what ``ros2 run``, ``ros2 action send_goal`` and
``ros2 topic echo`` do, for machines where ros2cli cannot be installed.

On a full ROS 2 Jazzy install use ``ros2`` itself; the spellings map one to one
(see the README).
"""
