<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="2.0"
  modelName="vsj_space_manipulator"
  guid="{5b1f0c7e-9a43-4d2e-b6f1-3c8a2e7d4f90}"
  description="Planar free-floating space manipulator with variable-stiffness joints (soft-grasp capture)"
  generationTool="vsj-cosim (hand-maintained modelDescription)"
  variableNamingConvention="structured"
  numberOfEventIndicators="0">
  <CoSimulation
    modelIdentifier="vsj_space_manipulator"
    canHandleVariableCommunicationStepSize="true"
    canGetAndSetFMUstate="true"
    canSerializeFMUstate="true"
    canNotUseMemoryManagementFunctions="true"/>
  <UnitDefinitions>
    <Unit name="kg"><BaseUnit kg="1"/></Unit>
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="s"><BaseUnit s="1"/></Unit>
    <Unit name="rad"><BaseUnit rad="1"/></Unit>
    <Unit name="rad/s"><BaseUnit rad="1" s="-1"/></Unit>
    <Unit name="m/s"><BaseUnit m="1" s="-1"/></Unit>
    <Unit name="N"><BaseUnit kg="1" m="1" s="-2"/></Unit>
    <Unit name="N.m"><BaseUnit kg="1" m="2" s="-2"/></Unit>
    <Unit name="kg.m2"><BaseUnit kg="1" m="2"/></Unit>
    <Unit name="N.m.s/rad"><BaseUnit kg="1" m="2" s="-1" rad="-1"/></Unit>
    <Unit name="N.m/rad"><BaseUnit kg="1" m="2" s="-2" rad="-1"/></Unit>
    <Unit name="N/m"><BaseUnit kg="1" s="-2"/></Unit>
    <Unit name="m/rev"><BaseUnit m="1" rad="-1" factor="0.15915494309189535"/></Unit>
    <Unit name="N.s"><BaseUnit kg="1" m="1" s="-1"/></Unit>
    <Unit name="N.m.s"><BaseUnit kg="1" m="2" s="-1"/></Unit>
    <Unit name="J"><BaseUnit kg="1" m="2" s="-2"/></Unit>
  </UnitDefinitions>
  <LogCategories>
    <Category name="logEvents" description="Steps, state changes and other events"/>
    <Category name="logStatusError" description="Errors: refused calls and values"/>
    <Category name="logStatusWarning" description="Warnings: inputs saturated at a physical limit"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="5" stepSize="0.01"/>
  <ModelVariables>
    <!-- index 1 -->
    <ScalarVariable name="base.m" valueReference="0" description="Base mass" causality="parameter" variability="fixed" initial="exact">
      <Real unit="kg" start="100.0"/>
    </ScalarVariable>
    <!-- index 2 -->
    <ScalarVariable name="base.J" valueReference="1" description="Base moment of inertia about its COM" causality="parameter" variability="fixed" initial="exact">
      <Real unit="kg.m2" start="16.666666666666668"/>
    </ScalarVariable>
    <!-- index 3 -->
    <ScalarVariable name="base.l0" valueReference="2" description="Distance from the base COM to joint 1 along the base x axis" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m" start="0.5"/>
    </ScalarVariable>
    <!-- index 4 -->
    <ScalarVariable name="link[1].m" valueReference="3" description="Mass of link 1" causality="parameter" variability="fixed" initial="exact">
      <Real unit="kg" start="10.0"/>
    </ScalarVariable>
    <!-- index 5 -->
    <ScalarVariable name="link[1].J" valueReference="4" description="Moment of inertia of link 1 about its COM" causality="parameter" variability="fixed" initial="exact">
      <Real unit="kg.m2" start="0.8333333333333334"/>
    </ScalarVariable>
    <!-- index 6 -->
    <ScalarVariable name="link[1].a" valueReference="5" description="Joint 1 to the COM of link 1" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m" start="0.5"/>
    </ScalarVariable>
    <!-- index 7 -->
    <ScalarVariable name="link[1].b" valueReference="6" description="COM of link 1 to the next joint (or the tip)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m" start="0.5"/>
    </ScalarVariable>
    <!-- index 8 -->
    <ScalarVariable name="link[2].m" valueReference="7" description="Mass of link 2" causality="parameter" variability="fixed" initial="exact">
      <Real unit="kg" start="10.0"/>
    </ScalarVariable>
    <!-- index 9 -->
    <ScalarVariable name="link[2].J" valueReference="8" description="Moment of inertia of link 2 about its COM" causality="parameter" variability="fixed" initial="exact">
      <Real unit="kg.m2" start="0.8333333333333334"/>
    </ScalarVariable>
    <!-- index 10 -->
    <ScalarVariable name="link[2].a" valueReference="9" description="Joint 2 to the COM of link 2" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m" start="0.5"/>
    </ScalarVariable>
    <!-- index 11 -->
    <ScalarVariable name="link[2].b" valueReference="10" description="COM of link 2 to the next joint (or the tip)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m" start="0.5"/>
    </ScalarVariable>
    <!-- index 12 -->
    <ScalarVariable name="joint[1].N" valueReference="11" description="Main-motor reduction ratio of joint 1" causality="parameter" variability="fixed" initial="exact">
      <Real start="100.0"/>
    </ScalarVariable>
    <!-- index 13 -->
    <ScalarVariable name="joint[1].Jd" valueReference="12" description="Main-motor rotor inertia of joint 1" causality="parameter" variability="fixed" initial="exact">
      <Real unit="kg.m2" start="0.0001"/>
    </ScalarVariable>
    <!-- index 14 -->
    <ScalarVariable name="joint[1].phid" valueReference="13" description="Main-motor viscous damping of joint 1" causality="parameter" variability="fixed" initial="exact">
      <Real unit="N.m.s/rad" start="0.001"/>
    </ScalarVariable>
    <!-- index 15 -->
    <ScalarVariable name="joint[1].Jr" valueReference="14" description="Adjustment-motor rotor inertia of joint 1" causality="parameter" variability="fixed" initial="exact">
      <Real unit="kg.m2" start="0.106"/>
    </ScalarVariable>
    <!-- index 16 -->
    <ScalarVariable name="joint[1].phir" valueReference="15" description="Adjustment-motor viscous damping of joint 1" causality="parameter" variability="fixed" initial="exact">
      <Real unit="N.m.s/rad" start="0.5"/>
    </ScalarVariable>
    <!-- index 17 -->
    <ScalarVariable name="joint[2].N" valueReference="16" description="Main-motor reduction ratio of joint 2" causality="parameter" variability="fixed" initial="exact">
      <Real start="100.0"/>
    </ScalarVariable>
    <!-- index 18 -->
    <ScalarVariable name="joint[2].Jd" valueReference="17" description="Main-motor rotor inertia of joint 2" causality="parameter" variability="fixed" initial="exact">
      <Real unit="kg.m2" start="0.0001"/>
    </ScalarVariable>
    <!-- index 19 -->
    <ScalarVariable name="joint[2].phid" valueReference="18" description="Main-motor viscous damping of joint 2" causality="parameter" variability="fixed" initial="exact">
      <Real unit="N.m.s/rad" start="0.001"/>
    </ScalarVariable>
    <!-- index 20 -->
    <ScalarVariable name="joint[2].Jr" valueReference="19" description="Adjustment-motor rotor inertia of joint 2" causality="parameter" variability="fixed" initial="exact">
      <Real unit="kg.m2" start="0.106"/>
    </ScalarVariable>
    <!-- index 21 -->
    <ScalarVariable name="joint[2].phir" valueReference="20" description="Adjustment-motor viscous damping of joint 2" causality="parameter" variability="fixed" initial="exact">
      <Real unit="N.m.s/rad" start="0.5"/>
    </ScalarVariable>
    <!-- index 22 -->
    <ScalarVariable name="vsj.L" valueReference="21" description="Lever length of the stiffness mechanism" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m" start="0.1"/>
    </ScalarVariable>
    <!-- index 23 -->
    <ScalarVariable name="vsj.ks" valueReference="22" description="Spring stiffness at the lever end" causality="parameter" variability="fixed" initial="exact">
      <Real unit="N/m" start="50000.0"/>
    </ScalarVariable>
    <!-- index 24 -->
    <ScalarVariable name="vsj.lead" valueReference="23" description="Ball-screw lead moving the lever pivot" causality="parameter" variability="fixed" initial="exact">
      <Real unit="m/rev" start="0.005"/>
    </ScalarVariable>
    <!-- index 25 -->
    <ScalarVariable name="vsj.k_min" valueReference="24" description="Lower stiffness stop (theta_r = 0)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="N.m/rad" start="500.0"/>
    </ScalarVariable>
    <!-- index 26 -->
    <ScalarVariable name="vsj.k_max" valueReference="25" description="Upper stiffness stop" causality="parameter" variability="fixed" initial="exact">
      <Real unit="N.m/rad" start="3000.0"/>
    </ScalarVariable>
    <!-- index 27 -->
    <ScalarVariable name="impact.t0" valueReference="26" description="Start time of the scheduled impact" causality="parameter" variability="fixed" initial="exact">
      <Real unit="s" start="2.0"/>
    </ScalarVariable>
    <!-- index 28 -->
    <ScalarVariable name="impact.duration" valueReference="27" description="Duration of the scheduled impact" causality="parameter" variability="fixed" initial="exact">
      <Real unit="s" start="0.1"/>
    </ScalarVariable>
    <!-- index 29 -->
    <ScalarVariable name="impact.Fx" valueReference="28" description="Impact force at the tip, inertial x" causality="parameter" variability="fixed" initial="exact">
      <Real unit="N" start="30.0"/>
    </ScalarVariable>
    <!-- index 30 -->
    <ScalarVariable name="impact.Fy" valueReference="29" description="Impact force at the tip, inertial y" causality="parameter" variability="fixed" initial="exact">
      <Real unit="N" start="40.0"/>
    </ScalarVariable>
    <!-- index 31 -->
    <ScalarVariable name="init.k[1]" valueReference="30" description="Initial stiffness of joint 1" causality="parameter" variability="fixed" initial="exact">
      <Real unit="N.m/rad" start="3000.0"/>
    </ScalarVariable>
    <!-- index 32 -->
    <ScalarVariable name="init.k[2]" valueReference="31" description="Initial stiffness of joint 2" causality="parameter" variability="fixed" initial="exact">
      <Real unit="N.m/rad" start="3000.0"/>
    </ScalarVariable>
    <!-- index 33 -->
    <ScalarVariable name="init.q[1]" valueReference="32" description="Initial angle of joint 1" causality="parameter" variability="fixed" initial="exact">
      <Real unit="rad" start="0.0"/>
    </ScalarVariable>
    <!-- index 34 -->
    <ScalarVariable name="init.q[2]" valueReference="33" description="Initial angle of joint 2" causality="parameter" variability="fixed" initial="exact">
      <Real unit="rad" start="0.0"/>
    </ScalarVariable>
    <!-- index 35 -->
    <ScalarVariable name="init.base_theta" valueReference="34" description="Initial base angle" causality="parameter" variability="fixed" initial="exact">
      <Real unit="rad" start="0.0"/>
    </ScalarVariable>
    <!-- index 36 -->
    <ScalarVariable name="stiffness_mode" valueReference="35" description="0 = motor (k follows theta_r), 1 = direct (k = clamp(k_cmd))" causality="parameter" variability="fixed" initial="exact">
      <Integer start="0" min="0" max="1"/>
    </ScalarVariable>
    <!-- index 37 -->
    <ScalarVariable name="solver.max_step" valueReference="36" description="Largest integrator substep inside a communication step" causality="parameter" variability="fixed" initial="exact">
      <Real unit="s" start="0.01"/>
    </ScalarVariable>
    <!-- index 38 -->
    <ScalarVariable name="tau_d[1]" valueReference="37" description="Main-motor torque of joint 1" causality="input" variability="continuous">
      <Real unit="N.m" start="0.0"/>
    </ScalarVariable>
    <!-- index 39 -->
    <ScalarVariable name="tau_d[2]" valueReference="38" description="Main-motor torque of joint 2" causality="input" variability="continuous">
      <Real unit="N.m" start="0.0"/>
    </ScalarVariable>
    <!-- index 40 -->
    <ScalarVariable name="tau_r[1]" valueReference="39" description="Adjustment-motor torque of joint 1" causality="input" variability="continuous">
      <Real unit="N.m" start="0.0"/>
    </ScalarVariable>
    <!-- index 41 -->
    <ScalarVariable name="tau_r[2]" valueReference="40" description="Adjustment-motor torque of joint 2" causality="input" variability="continuous">
      <Real unit="N.m" start="0.0"/>
    </ScalarVariable>
    <!-- index 42 -->
    <ScalarVariable name="k_cmd[1]" valueReference="41" description="Commanded stiffness of joint 1 (direct mode)" causality="input" variability="continuous">
      <Real unit="N.m/rad" start="3000.0"/>
    </ScalarVariable>
    <!-- index 43 -->
    <ScalarVariable name="k_cmd[2]" valueReference="42" description="Commanded stiffness of joint 2 (direct mode)" causality="input" variability="continuous">
      <Real unit="N.m/rad" start="3000.0"/>
    </ScalarVariable>
    <!-- index 44 -->
    <ScalarVariable name="brake[1]" valueReference="43" description="Main-motor brake of joint 1" causality="input" variability="discrete">
      <Boolean start="false"/>
    </ScalarVariable>
    <!-- index 45 -->
    <ScalarVariable name="brake[2]" valueReference="44" description="Main-motor brake of joint 2" causality="input" variability="discrete">
      <Boolean start="false"/>
    </ScalarVariable>
    <!-- index 46 -->
    <ScalarVariable name="F_ext[1]" valueReference="45" description="External force at the tip, inertial x (added to the impact)" causality="input" variability="continuous">
      <Real unit="N" start="0.0"/>
    </ScalarVariable>
    <!-- index 47 -->
    <ScalarVariable name="F_ext[2]" valueReference="46" description="External force at the tip, inertial y (added to the impact)" causality="input" variability="continuous">
      <Real unit="N" start="0.0"/>
    </ScalarVariable>
    <!-- index 48 -->
    <ScalarVariable name="tau_base" valueReference="47" description="Torque on the base (reaction wheels)" causality="input" variability="continuous">
      <Real unit="N.m" start="0.0"/>
    </ScalarVariable>
    <!-- index 49 -->
    <ScalarVariable name="base.x" valueReference="48" description="Base COM x, inertial" causality="output" variability="continuous">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- index 50 -->
    <ScalarVariable name="base.y" valueReference="49" description="Base COM y, inertial" causality="output" variability="continuous">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- index 51 -->
    <ScalarVariable name="base.theta" valueReference="50" description="Base angle, absolute" causality="output" variability="continuous">
      <Real unit="rad"/>
    </ScalarVariable>
    <!-- index 52 -->
    <ScalarVariable name="base.vx" valueReference="51" description="Base COM velocity x, inertial" causality="output" variability="continuous">
      <Real unit="m/s"/>
    </ScalarVariable>
    <!-- index 53 -->
    <ScalarVariable name="base.vy" valueReference="52" description="Base COM velocity y, inertial" causality="output" variability="continuous">
      <Real unit="m/s"/>
    </ScalarVariable>
    <!-- index 54 -->
    <ScalarVariable name="base.omega" valueReference="53" description="Base angular velocity" causality="output" variability="continuous">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <!-- index 55 -->
    <ScalarVariable name="q[1]" valueReference="54" description="Link-side angle of joint 1" causality="output" variability="continuous">
      <Real unit="rad"/>
    </ScalarVariable>
    <!-- index 56 -->
    <ScalarVariable name="q[2]" valueReference="55" description="Link-side angle of joint 2" causality="output" variability="continuous">
      <Real unit="rad"/>
    </ScalarVariable>
    <!-- index 57 -->
    <ScalarVariable name="qd[1]" valueReference="56" description="Link-side rate of joint 1" causality="output" variability="continuous">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <!-- index 58 -->
    <ScalarVariable name="qd[2]" valueReference="57" description="Link-side rate of joint 2" causality="output" variability="continuous">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <!-- index 59 -->
    <ScalarVariable name="theta_d[1]" valueReference="58" description="Main-motor rotor angle of joint 1" causality="output" variability="continuous">
      <Real unit="rad"/>
    </ScalarVariable>
    <!-- index 60 -->
    <ScalarVariable name="theta_d[2]" valueReference="59" description="Main-motor rotor angle of joint 2" causality="output" variability="continuous">
      <Real unit="rad"/>
    </ScalarVariable>
    <!-- index 61 -->
    <ScalarVariable name="theta_d_dot[1]" valueReference="60" description="Main-motor rotor rate of joint 1" causality="output" variability="continuous">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <!-- index 62 -->
    <ScalarVariable name="theta_d_dot[2]" valueReference="61" description="Main-motor rotor rate of joint 2" causality="output" variability="continuous">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <!-- index 63 -->
    <ScalarVariable name="theta_r[1]" valueReference="62" description="Adjustment-motor angle of joint 1 (0 at k_min)" causality="output" variability="continuous">
      <Real unit="rad"/>
    </ScalarVariable>
    <!-- index 64 -->
    <ScalarVariable name="theta_r[2]" valueReference="63" description="Adjustment-motor angle of joint 2 (0 at k_min)" causality="output" variability="continuous">
      <Real unit="rad"/>
    </ScalarVariable>
    <!-- index 65 -->
    <ScalarVariable name="theta_r_dot[1]" valueReference="64" description="Adjustment-motor rate of joint 1" causality="output" variability="continuous">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <!-- index 66 -->
    <ScalarVariable name="theta_r_dot[2]" valueReference="65" description="Adjustment-motor rate of joint 2" causality="output" variability="continuous">
      <Real unit="rad/s"/>
    </ScalarVariable>
    <!-- index 67 -->
    <ScalarVariable name="k[1]" valueReference="66" description="Stiffness of joint 1" causality="output" variability="continuous">
      <Real unit="N.m/rad"/>
    </ScalarVariable>
    <!-- index 68 -->
    <ScalarVariable name="k[2]" valueReference="67" description="Stiffness of joint 2" causality="output" variability="continuous">
      <Real unit="N.m/rad"/>
    </ScalarVariable>
    <!-- index 69 -->
    <ScalarVariable name="deflection[1]" valueReference="68" description="Spring deflection q - theta_d/N of joint 1" causality="output" variability="continuous">
      <Real unit="rad"/>
    </ScalarVariable>
    <!-- index 70 -->
    <ScalarVariable name="deflection[2]" valueReference="69" description="Spring deflection q - theta_d/N of joint 2" causality="output" variability="continuous">
      <Real unit="rad"/>
    </ScalarVariable>
    <!-- index 71 -->
    <ScalarVariable name="tau_spring[1]" valueReference="70" description="Spring torque -k (q - theta_d/N) on link 1" causality="output" variability="continuous">
      <Real unit="N.m"/>
    </ScalarVariable>
    <!-- index 72 -->
    <ScalarVariable name="tau_spring[2]" valueReference="71" description="Spring torque -k (q - theta_d/N) on link 2" causality="output" variability="continuous">
      <Real unit="N.m"/>
    </ScalarVariable>
    <!-- index 73 -->
    <ScalarVariable name="tau_R[1]" valueReference="72" description="Resistance torque on adjustment motor 1, 0.5 s^2 dk/dtheta_r" causality="output" variability="continuous">
      <Real unit="N.m"/>
    </ScalarVariable>
    <!-- index 74 -->
    <ScalarVariable name="tau_R[2]" valueReference="73" description="Resistance torque on adjustment motor 2, 0.5 s^2 dk/dtheta_r" causality="output" variability="continuous">
      <Real unit="N.m"/>
    </ScalarVariable>
    <!-- index 75 -->
    <ScalarVariable name="ee.x" valueReference="74" description="End-effector tip x, inertial" causality="output" variability="continuous">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- index 76 -->
    <ScalarVariable name="ee.y" valueReference="75" description="End-effector tip y, inertial" causality="output" variability="continuous">
      <Real unit="m"/>
    </ScalarVariable>
    <!-- index 77 -->
    <ScalarVariable name="ee.vx" valueReference="76" description="End-effector tip velocity x, inertial" causality="output" variability="continuous">
      <Real unit="m/s"/>
    </ScalarVariable>
    <!-- index 78 -->
    <ScalarVariable name="ee.vy" valueReference="77" description="End-effector tip velocity y, inertial" causality="output" variability="continuous">
      <Real unit="m/s"/>
    </ScalarVariable>
    <!-- index 79 -->
    <ScalarVariable name="momentum.Px" valueReference="78" description="Linear momentum x of the bodies" causality="output" variability="continuous">
      <Real unit="N.s"/>
    </ScalarVariable>
    <!-- index 80 -->
    <ScalarVariable name="momentum.Py" valueReference="79" description="Linear momentum y of the bodies" causality="output" variability="continuous">
      <Real unit="N.s"/>
    </ScalarVariable>
    <!-- index 81 -->
    <ScalarVariable name="momentum.L" valueReference="80" description="Angular momentum of the bodies about the system COM (rotor spin excluded)" causality="output" variability="continuous">
      <Real unit="N.m.s"/>
    </ScalarVariable>
    <!-- index 82 -->
    <ScalarVariable name="energy" valueReference="81" description="Total mechanical energy: bodies, rotor spin and springs" causality="output" variability="continuous">
      <Real unit="J"/>
    </ScalarVariable>
    <!-- index 83 -->
    <ScalarVariable name="contact" valueReference="82" description="True while the scheduled impact force acts (t0 &lt;= t &lt; t0 + duration)" causality="output" variability="discrete">
      <Boolean/>
    </ScalarVariable>
    <!-- index 84 -->
    <ScalarVariable name="joint[1].tau_r_max" valueReference="83" description="Adjustment-motor peak torque of joint 1: tau_r[1] is saturated at +- this. The default, the largest finite double, never binds (the reference motor's peak is 20 N.m)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="N.m" start="1.7976931348623157e308"/>
    </ScalarVariable>
    <!-- index 85 -->
    <ScalarVariable name="joint[2].tau_r_max" valueReference="84" description="Adjustment-motor peak torque of joint 2: tau_r[2] is saturated at +- this. The default, the largest finite double, never binds (the reference motor's peak is 20 N.m)" causality="parameter" variability="fixed" initial="exact">
      <Real unit="N.m" start="1.7976931348623157e308"/>
    </ScalarVariable>
    <!-- index 86 -->
    <ScalarVariable name="ee.Fx" valueReference="85" description="Tip force sensor, inertial x: the external force on the tip (the scheduled impact while it acts, plus F_ext[1])" causality="output" variability="continuous">
      <Real unit="N"/>
    </ScalarVariable>
    <!-- index 87 -->
    <ScalarVariable name="ee.Fy" valueReference="86" description="Tip force sensor, inertial y: the external force on the tip (the scheduled impact while it acts, plus F_ext[2])" causality="output" variability="continuous">
      <Real unit="N"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="49" dependencies=""/>
      <Unknown index="50" dependencies=""/>
      <Unknown index="51" dependencies=""/>
      <Unknown index="52" dependencies=""/>
      <Unknown index="53" dependencies=""/>
      <Unknown index="54" dependencies=""/>
      <Unknown index="55" dependencies=""/>
      <Unknown index="56" dependencies=""/>
      <Unknown index="57" dependencies=""/>
      <Unknown index="58" dependencies=""/>
      <Unknown index="59" dependencies=""/>
      <Unknown index="60" dependencies=""/>
      <Unknown index="61" dependencies=""/>
      <Unknown index="62" dependencies=""/>
      <Unknown index="63" dependencies=""/>
      <Unknown index="64" dependencies=""/>
      <Unknown index="65" dependencies=""/>
      <Unknown index="66" dependencies=""/>
      <Unknown index="67" dependencies=""/>
      <Unknown index="68" dependencies=""/>
      <Unknown index="69" dependencies=""/>
      <Unknown index="70" dependencies=""/>
      <Unknown index="71" dependencies=""/>
      <Unknown index="72" dependencies=""/>
      <Unknown index="73" dependencies=""/>
      <Unknown index="74" dependencies=""/>
      <Unknown index="75" dependencies=""/>
      <Unknown index="76" dependencies=""/>
      <Unknown index="77" dependencies=""/>
      <Unknown index="78" dependencies=""/>
      <Unknown index="79" dependencies=""/>
      <Unknown index="80" dependencies=""/>
      <Unknown index="81" dependencies=""/>
      <Unknown index="82" dependencies=""/>
      <Unknown index="83" dependencies=""/>
      <Unknown index="86" dependencies="46" dependenciesKind="constant"/>
      <Unknown index="87" dependencies="47" dependenciesKind="constant"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="49" dependencies=""/>
      <Unknown index="50" dependencies=""/>
      <Unknown index="51" dependencies="35" dependenciesKind="dependent"/>
      <Unknown index="52" dependencies=""/>
      <Unknown index="53" dependencies=""/>
      <Unknown index="54" dependencies=""/>
      <Unknown index="55" dependencies="33" dependenciesKind="dependent"/>
      <Unknown index="56" dependencies="34" dependenciesKind="dependent"/>
      <Unknown index="57" dependencies=""/>
      <Unknown index="58" dependencies=""/>
      <Unknown index="59" dependencies="12 33" dependenciesKind="dependent dependent"/>
      <Unknown index="60" dependencies="17 34" dependenciesKind="dependent dependent"/>
      <Unknown index="61" dependencies=""/>
      <Unknown index="62" dependencies=""/>
      <Unknown index="63" dependencies="22 23 24 25 26 31" dependenciesKind="dependent dependent dependent dependent dependent dependent"/>
      <Unknown index="64" dependencies="22 23 24 25 26 32" dependenciesKind="dependent dependent dependent dependent dependent dependent"/>
      <Unknown index="65" dependencies=""/>
      <Unknown index="66" dependencies=""/>
      <Unknown index="67" dependencies="22 23 24 25 26 31 36" dependenciesKind="dependent dependent dependent dependent dependent dependent dependent"/>
      <Unknown index="68" dependencies="22 23 24 25 26 32 36" dependenciesKind="dependent dependent dependent dependent dependent dependent dependent"/>
      <Unknown index="69" dependencies=""/>
      <Unknown index="70" dependencies=""/>
      <Unknown index="71" dependencies=""/>
      <Unknown index="72" dependencies=""/>
      <Unknown index="73" dependencies=""/>
      <Unknown index="74" dependencies=""/>
      <Unknown index="75" dependencies="3 6 7 10 11 33 34 35" dependenciesKind="dependent dependent dependent dependent dependent dependent dependent dependent"/>
      <Unknown index="76" dependencies="3 6 7 10 11 33 34 35" dependenciesKind="dependent dependent dependent dependent dependent dependent dependent dependent"/>
      <Unknown index="77" dependencies=""/>
      <Unknown index="78" dependencies=""/>
      <Unknown index="79" dependencies=""/>
      <Unknown index="80" dependencies=""/>
      <Unknown index="81" dependencies=""/>
      <Unknown index="82" dependencies=""/>
      <Unknown index="83" dependencies="27 28" dependenciesKind="dependent dependent"/>
      <Unknown index="86" dependencies="27 28 29 46" dependenciesKind="dependent dependent dependent dependent"/>
      <Unknown index="87" dependencies="27 28 30 47" dependenciesKind="dependent dependent dependent dependent"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
