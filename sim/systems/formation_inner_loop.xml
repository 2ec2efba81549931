<?xml version="1.0"?>
<!--
  formation's inner loop: the autopilot the paper assumes behind its NMPC (eq. 2.1).

  It takes a commanded true airspeed, roll angle and altitude, clamps them to the
  aircraft's limits, and flies them:
    roll hold      -> ailerons   (shaping lag on the command, P on roll error, roll-rate damping)
    coordination   -> rudder     (sideslip feedback plus a washed-out yaw damper)
    altitude hold  -> elevator   (altitude error -> climb-rate command -> PI, pitch-rate damping,
                                  bank feed-forward of the extra lift a level turn needs)
    airspeed hold  -> throttle   (PI), and speed brake when the throttle is at idle and too fast

  Every gain and limit is a property under formation/ so that the Python plant (sim/airframes.py)
  sets them per aircraft and the MAVLink bridge can expose them as parameters. Surface commands
  are trim + feedback: the plant trims the aircraft with formation/engaged = 0 (the outputs then
  write back the trim routine's own values) and engages the loop afterwards.

  Sign conventions (JSBSim): aileron-cmd-norm > 0 rolls right, elevator-cmd-norm > 0 pitches
  the nose down, rudder-cmd-norm > 0 yaws the nose left; beta > 0 is wind from the right.
-->
<system name="formation_inner_loop">

  <property value="0">formation/engaged</property>
  <property value="0">formation/roll-cmd-rad</property>
  <property value="150">formation/airspeed-cmd-mps</property>
  <property value="10000">formation/altitude-cmd-ft</property>

  <property value="0.5236">formation/limits/roll-max-rad</property>
  <property value="100">formation/limits/airspeed-min-mps</property>
  <property value="200">formation/limits/airspeed-max-mps</property>
  <property value="50">formation/limits/climb-rate-max-fps</property>
  <property value="1000">formation/limits/altitude-min-ft</property>
  <property value="20000">formation/limits/altitude-max-ft</property>

  <property value="0">formation/trim/aileron</property>
  <property value="0">formation/trim/elevator</property>
  <property value="0">formation/trim/rudder</property>
  <property value="0.5">formation/trim/throttle</property>
  <property value="150">formation/trim/airspeed-mps</property>

  <property value="300">formation/gains/qbar-ref-psf</property>
  <property value="0.3">formation/gains/roll-shaping-s</property>
  <property value="2.0">formation/gains/roll-kp</property>
  <property value="0.3">formation/gains/roll-rate-kd</property>
  <property value="0.0">formation/gains/roll-ki</property>
  <property value="2.0">formation/gains/beta-kp</property>
  <property value="0.5">formation/gains/yaw-rate-kd</property>
  <property value="0.1">formation/gains/altitude-kp</property>
  <property value="0.02">formation/gains/climb-rate-kp</property>
  <property value="0.005">formation/gains/climb-rate-ki</property>
  <property value="0.5">formation/gains/pitch-rate-kd</property>
  <property value="0.0">formation/gains/bank-lift-ff</property>
  <property value="1.5">formation/gains/airspeed-shaping-s</property>
  <property value="0.05">formation/gains/airspeed-kp</property>
  <property value="0.01">formation/gains/airspeed-ki</property>
  <property value="0.2">formation/gains/speedbrake-kp</property>

  <channel name="formation commands" execrate="3">
    <!-- PID triggers (JSBSim): 0 integrates, > 0 holds the integrator (anti-windup), < 0 resets it -->
    <fcs_function name="formation/gains/schedule">
      <!-- surface gains scale with 1/dynamic pressure about the trim point (qbar-ref-psf) -->
      <function>
        <quotient>
          <property>formation/gains/qbar-ref-psf</property>
          <max><property>aero/qbar-psf</property><value>1</value></max>
        </quotient>
      </function>
      <clipto><min>0.3</min><max>3</max></clipto>
    </fcs_function>
    <fcs_function name="formation/gains/roll-shaping-inv-s">
      <function>
        <quotient><value>1</value><max><property>formation/gains/roll-shaping-s</property><value>0.01</value></max></quotient>
      </function>
    </fcs_function>
    <pure_gain name="formation/cmd/roll-clamped-rad">
      <input>formation/roll-cmd-rad</input>
      <gain>1.0</gain>
      <clipto>
        <min>-formation/limits/roll-max-rad</min>
        <max>formation/limits/roll-max-rad</max>
      </clipto>
    </pure_gain>
    <lag_filter name="formation/cmd/roll-shaped-rad">
      <input>formation/cmd/roll-clamped-rad</input>
      <c1>formation/gains/roll-shaping-inv-s</c1>
    </lag_filter>
    <pure_gain name="formation/cmd/airspeed-clamped-mps">
      <input>formation/airspeed-cmd-mps</input>
      <gain>1.0</gain>
      <clipto>
        <min>formation/limits/airspeed-min-mps</min>
        <max>formation/limits/airspeed-max-mps</max>
      </clipto>
    </pure_gain>
    <fcs_function name="formation/gains/airspeed-shaping-inv-s">
      <function>
        <quotient><value>1</value><max><property>formation/gains/airspeed-shaping-s</property><value>0.01</value></max></quotient>
      </function>
    </fcs_function>
    <!-- shaped about the trim airspeed, so that the filter starts from rest whatever JSBSim's first pass saw -->
    <summer name="formation/cmd/airspeed-step-mps">
      <input>formation/cmd/airspeed-clamped-mps</input>
      <input>-formation/trim/airspeed-mps</input>
    </summer>
    <lag_filter name="formation/cmd/airspeed-step-shaped-mps">
      <input>formation/cmd/airspeed-step-mps</input>
      <c1>formation/gains/airspeed-shaping-inv-s</c1>
    </lag_filter>
    <summer name="formation/cmd/airspeed-shaped-mps">
      <input>formation/trim/airspeed-mps</input>
      <input>formation/cmd/airspeed-step-shaped-mps</input>
    </summer>
    <pure_gain name="formation/state/airspeed-mps">
      <input>velocities/vtrue-fps</input>
      <gain>0.3048</gain>
    </pure_gain>
  </channel>

  <channel name="formation roll hold" execrate="3">
    <summer name="formation/roll/error-rad">
      <input>formation/cmd/roll-shaped-rad</input>
      <input>-attitude/phi-rad</input>
    </summer>
    <switch name="formation/roll/trigger">
      <default value="0"/>
      <test value="-1">formation/engaged LT 0.5</test>
      <test logic="OR" value="1">
        <test logic="AND">
          formation/roll/aileron GE 0.999
          formation/roll/error-rad GT 0
        </test>
        <test logic="AND">
          formation/roll/aileron LE -0.999
          formation/roll/error-rad LT 0
        </test>
      </test>
    </switch>
    <pid name="formation/roll/pid">
      <input>formation/roll/error-rad</input>
      <kp>formation/gains/roll-kp</kp>
      <ki>formation/gains/roll-ki</ki>
      <kd>0</kd>
      <trigger>formation/roll/trigger</trigger>
      <clipto><min>-1</min><max>1</max></clipto>
    </pid>
    <fcs_function name="formation/roll/aileron">
      <function>
        <sum>
          <property>formation/trim/aileron</property>
          <product>
            <property>formation/gains/schedule</property>
            <difference>
              <property>formation/roll/pid</property>
              <product>
                <property>formation/gains/roll-rate-kd</property>
                <property>velocities/p-rad_sec</property>
              </product>
            </difference>
          </product>
        </sum>
      </function>
      <clipto><min>-1</min><max>1</max></clipto>
    </fcs_function>
    <switch name="formation/roll/aileron-out">
      <default value="fcs/aileron-cmd-norm"/>
      <test value="formation/roll/aileron">formation/engaged GT 0.5</test>
      <output>fcs/aileron-cmd-norm</output>
    </switch>
  </channel>

  <channel name="formation turn coordination" execrate="3">
    <washout_filter name="formation/yaw/rate-washout">
      <input>velocities/r-rad_sec</input>
      <c1>1.0</c1>
    </washout_filter>
    <fcs_function name="formation/yaw/rudder">
      <function>
        <sum>
          <property>formation/trim/rudder</property>
          <product>
            <property>formation/gains/schedule</property>
            <difference>
              <product>
                <property>formation/gains/yaw-rate-kd</property>
                <property>formation/yaw/rate-washout</property>
              </product>
              <product>
                <property>formation/gains/beta-kp</property>
                <property>aero/beta-rad</property>
              </product>
            </difference>
          </product>
        </sum>
      </function>
      <clipto><min>-1</min><max>1</max></clipto>
    </fcs_function>
    <switch name="formation/yaw/rudder-out">
      <default value="fcs/rudder-cmd-norm"/>
      <test value="formation/yaw/rudder">formation/engaged GT 0.5</test>
      <output>fcs/rudder-cmd-norm</output>
    </switch>
  </channel>

  <channel name="formation altitude hold" execrate="3">
    <pure_gain name="formation/cmd/altitude-clamped-ft">
      <input>formation/altitude-cmd-ft</input>
      <gain>1.0</gain>
      <clipto>
        <min>formation/limits/altitude-min-ft</min>
        <max>formation/limits/altitude-max-ft</max>
      </clipto>
    </pure_gain>
    <fcs_function name="formation/alt/climb-rate-cmd-fps">
      <function>
        <product>
          <property>formation/gains/altitude-kp</property>
          <difference>
            <property>formation/cmd/altitude-clamped-ft</property>
            <property>position/h-sl-ft</property>
          </difference>
        </product>
      </function>
      <clipto>
        <min>-formation/limits/climb-rate-max-fps</min>
        <max>formation/limits/climb-rate-max-fps</max>
      </clipto>
    </fcs_function>
    <summer name="formation/alt/climb-rate-error-fps">
      <input>formation/alt/climb-rate-cmd-fps</input>
      <input>-velocities/h-dot-fps</input>
    </summer>
    <switch name="formation/alt/trigger">
      <default value="0"/>
      <test value="-1">formation/engaged LT 0.5</test>
      <test logic="OR" value="1">
        <test logic="AND">
          formation/alt/elevator LE -0.999
          formation/alt/climb-rate-error-fps GT 0
        </test>
        <test logic="AND">
          formation/alt/elevator GE 0.999
          formation/alt/climb-rate-error-fps LT 0
        </test>
      </test>
    </switch>
    <pid name="formation/alt/pid">
      <input>formation/alt/climb-rate-error-fps</input>
      <kp>formation/gains/climb-rate-kp</kp>
      <ki>formation/gains/climb-rate-ki</ki>
      <kd>0</kd>
      <trigger>formation/alt/trigger</trigger>
      <clipto><min>-1</min><max>1</max></clipto>
    </pid>
    <fcs_function name="formation/alt/elevator">
      <function>
        <sum>
          <property>formation/trim/elevator</property>
          <product>
            <property>formation/gains/schedule</property>
            <difference>
              <product>
                <property>formation/gains/pitch-rate-kd</property>
                <property>velocities/q-rad_sec</property>
              </product>
              <sum>
                <property>formation/alt/pid</property>
                <product>
                  <property>formation/gains/bank-lift-ff</property>
                  <difference>
                    <quotient>
                      <value>1</value>
                      <max><cos><property>attitude/phi-rad</property></cos><value>0.5</value></max>
                    </quotient>
                    <value>1</value>
                  </difference>
                </product>
              </sum>
            </difference>
          </product>
        </sum>
      </function>
      <clipto><min>-1</min><max>1</max></clipto>
    </fcs_function>
    <switch name="formation/alt/elevator-out">
      <default value="fcs/elevator-cmd-norm"/>
      <test value="formation/alt/elevator">formation/engaged GT 0.5</test>
      <output>fcs/elevator-cmd-norm</output>
    </switch>
  </channel>

  <channel name="formation airspeed hold" execrate="3">
    <summer name="formation/speed/error-mps">
      <input>formation/cmd/airspeed-shaped-mps</input>
      <input>-formation/state/airspeed-mps</input>
    </summer>
    <switch name="formation/speed/trigger">
      <default value="0"/>
      <test value="-1">formation/engaged LT 0.5</test>
      <test logic="OR" value="1">
        <test logic="AND">
          formation/speed/throttle GE 0.999
          formation/speed/error-mps GT 0
        </test>
        <test logic="AND">
          formation/speed/throttle LE 0.001
          formation/speed/error-mps LT 0
        </test>
      </test>
    </switch>
    <pid name="formation/speed/pid">
      <input>formation/speed/error-mps</input>
      <kp>formation/gains/airspeed-kp</kp>
      <ki>formation/gains/airspeed-ki</ki>
      <kd>0</kd>
      <trigger>formation/speed/trigger</trigger>
      <clipto><min>-1</min><max>1</max></clipto>
    </pid>
    <fcs_function name="formation/speed/throttle">
      <function>
        <sum>
          <property>formation/trim/throttle</property>
          <property>formation/speed/pid</property>
        </sum>
      </function>
      <clipto><min>0</min><max>1</max></clipto>
    </fcs_function>
    <switch name="formation/speed/throttle-out">
      <default value="fcs/throttle-cmd-norm[0]"/>
      <test value="formation/speed/throttle">formation/engaged GT 0.5</test>
      <output>fcs/throttle-cmd-norm[0]</output>
    </switch>
    <fcs_function name="formation/speed/speedbrake">
      <function>
        <product>
          <property>formation/gains/speedbrake-kp</property>
          <difference>
            <property>formation/state/airspeed-mps</property>
            <property>formation/cmd/airspeed-clamped-mps</property>
          </difference>
        </product>
      </function>
      <clipto><min>0</min><max>1</max></clipto>
    </fcs_function>
    <switch name="formation/speed/speedbrake-out">
      <default value="0"/>
      <test value="formation/speed/speedbrake">
        formation/engaged GT 0.5
        formation/speed/throttle LT 0.02
      </test>
      <output>fcs/speedbrake-cmd-norm</output>
    </switch>
  </channel>

</system>
