"""Grasping by visual servoing on the projected arrow (seed Sec. 4, 5.3): system 000's
servo domain package.

1. The goal: ``T_w_t`` (Eq. 3) and the servo's goal camera pose, the grasp pose raised
   ``ServoParams.pregrasp_m`` along the approach (Eqs. 4, 5); of the two tool frames,
   among those that can be reached and seen, the one leaving the joints the most room.
2. The arrow (Sec. 3.4) drawn on the side the wrist camera looks at, through the
   patterns' conflict resolution, the longest that the goal image holds with margin
   (:func:`~camproj.servo.arrow.fitted_arrows`); the goal image a′…d′ its vertices seen
   from the goal pose.
3. The start: the goal backed off along the optical axis, perturbed for the study's
   several start poses (:func:`~camproj.servo.loop.approach_start`). The wrist view
   blanked and with the arrow; a, b, c, d by Hough on the difference
   (``_core.arrow_features``), matched by the arrow's structure and checked against its
   table geometry (Sec. 4.3).
4. The projector shows only the four vertices as dots (Sec. 5.3); each point is moved to
   its dot's centroid, then tracked by pyramidal KLT (``_core.klt_track``). Each step:
   the camera pose from the four points (:class:`~camproj.servo.pose.PoseEstimator`),
   the pose error to the goal, the control law (SIPVS, or ViSP's IBVS / PBVS), the
   camera twist to joint velocities through the arm's Jacobian (damped least squares,
   null-space joint-limit avoidance), speed limits (ISO 10218-1 near the person).
5. Converged (or settled): descend along the approach, close, lift, carry to the hand-
   over point and release (:func:`~camproj.servo.deliver.grasp_and_deliver`). A safety
   condition (features lost, a point leaving the image, a joint limit, contact, too many
   steps) stops the arm and names the failure.

The loop sees the wrist images, the bitmap it chose, the encoders, the arm's model, its
contact sensing and the calibrations (system, hand–eye). Errors against the truth are
computed by the evaluator (:mod:`camproj.eval.grasp`), never fed back.

Modules: :mod:`~camproj.servo.params` (every parameter, as data), ``goal`` (Eqs. 3–5),
``handeye`` (Tsai), ``arrow``, ``dots``, ``pose``, ``motion`` (twists to joints),
``loop`` (the servo), ``deliver`` (descend, close, lift, carry, release), ``figures``.
"""
