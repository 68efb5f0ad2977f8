# modquad on a full ROS 2 Jazzy (ros2 CLI, launch, rosbag2, rviz2 available), same packages.
#
#   docker build -f docker/Dockerfile -t modquad .
#   docker run --rm -it --network host -e ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST modquad \
#     bash -c "ros2 run modquad_opt planner_node & sleep 2; modquad-plan --service case1"
#   docker run --rm -it --network host modquad \
#     ros2 launch modquad_bringup flight.launch.py trajectory:=circle   # planner+sim+controller
#
# The six packages: modquad_msgs <- modquad_common <- {modquad_opt, modquad_sim, modquad_ctrl}
# <- modquad_bringup (the closed loop modquad-fly, the evaluation, flight.launch.py and the
# shared config/control.yaml).
#
# Not built on the development machines (they have no Docker engine); it uses only the official
# image, Ubuntu's packages and PyPI.
FROM ros:jazzy-ros-base

# Ubuntu's package versions are not pinned: the base tag moves with Jazzy's sync releases and the
# archive drops superseded versions, so a pin would break the build; the image is as current as
# its ros:jazzy base.
# hadolint ignore=DL3008
RUN apt-get update && apt-get install -y --no-install-recommends \
        python3-numpy python3-scipy python3-yaml python3-matplotlib python3-threadpoolctl \
        python3-pytest python3-hypothesis python3-pip \
        ros-jazzy-rosbag2-storage-mcap \
    && rm -rf /var/lib/apt/lists/*
# rosbags (bag writing for the recorder / modquad-inspect) is not packaged by Ubuntu.
RUN pip3 install --no-cache-dir --break-system-packages rosbags==0.11.9

ENV ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
WORKDIR /modquad_ws
# VERSION is read by the packages' setup.py (one version for the repository); pyproject.toml and
# ament_flake8.ini configure the lint tests of `colcon test`.
COPY VERSION pyproject.toml ament_flake8.ini ./
COPY src/ src/
RUN . /opt/ros/jazzy/setup.sh && colcon build
# The build is usable: modquad_bringup is indexed, its launch file loads under the launch system
# (the PyPI workspace has none) and the ROS-free closed loop flies a structure for 1 s.
RUN . /opt/ros/jazzy/setup.sh && . install/setup.sh \
    && ros2 pkg prefix modquad_bringup \
    && ros2 launch modquad_bringup flight.launch.py --show-args \
    && install/modquad_bringup/lib/modquad_bringup/modquad-fly five_equal --duration 1 > /dev/null
# Source ROS and the workspace in every shell; put the user-facing commands on PATH. The single
# quotes are meant: $PATH is expanded when a shell starts, not when the image is built.
# hadolint ignore=SC2016
RUN printf '%s\n' '. /opt/ros/jazzy/setup.bash' '. /modquad_ws/install/setup.bash' \
        'export PATH="/modquad_ws/install/modquad_opt/lib/modquad_opt:/modquad_ws/install/modquad_sim/lib/modquad_sim:/modquad_ws/install/modquad_ctrl/lib/modquad_ctrl:/modquad_ws/install/modquad_bringup/lib/modquad_bringup:$PATH"' \
        >> /etc/bash.bashrc
SHELL ["/bin/bash", "-c"]
ENTRYPOINT ["/bin/bash", "-c", "source /opt/ros/jazzy/setup.bash && source /modquad_ws/install/setup.bash && export PATH=/modquad_ws/install/modquad_opt/lib/modquad_opt:/modquad_ws/install/modquad_sim/lib/modquad_sim:/modquad_ws/install/modquad_ctrl/lib/modquad_ctrl:/modquad_ws/install/modquad_bringup/lib/modquad_bringup:$PATH && exec \"$@\"", "--"]
CMD ["bash"]
