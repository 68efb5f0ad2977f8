"""The planner's model of a layout: fitness, moment sums, polyomino shapes, compact layouts and
the layout graph (articulation points, removable modules).
"""
