<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="2.0"
  modelName="vsj_controller"
  guid="{6c0e3a52-3f7e-4d1b-9a55-0b7a1c2d9e41}"
  description="The VSJ soft-grasp controller (SPEC section 4): the plant's outputs in, the commands out, one command per communication point"
  generationTool="vsj-cosim fmu-kit"
  variableNamingConvention="structured"
  numberOfEventIndicators="0">
  <CoSimulation
    modelIdentifier="vsj_controller"
    canHandleVariableCommunicationStepSize="false"
    canNotUseMemoryManagementFunctions="true"/>
  <LogCategories>
    <Category name="logEvents" description="Steps and state changes"/>
    <Category name="logStatusError" description="Refused calls and values"/>
  </LogCategories>
  <DefaultExperiment startTime="0.0" stopTime="5.0" stepSize="0.01"/>
  <ModelVariables>
    <!-- index 1 -->
    <ScalarVariable name="transport" valueReference="0" description="embedded: the policy runs inside the FMU; zenoh: each step queries a running controller (controller-svc or any SPEC section 3 controller)" causality="parameter" variability="fixed" initial="exact">
      <String start="embedded"/>
    </ScalarVariable>
    <!-- index 2 -->
    <ScalarVariable name="policy" valueReference="1" description="the control policy (embedded): any name vsj_protocol::PolicyKind knows, such as soft-grasp or fixed" causality="parameter" variability="fixed" initial="exact">
      <String start="soft-grasp"/>
    </ScalarVariable>
    <!-- index 3 -->
    <ScalarVariable name="settings" valueReference="2" description="the controller's TOML settings (embedded), as controller-svc --config reads them: [soft_grasp], [fixed], ...; empty for the defaults" causality="parameter" variability="fixed" initial="exact">
      <String start=""/>
    </ScalarVariable>
    <!-- index 4 -->
    <ScalarVariable name="step" valueReference="3" description="the communication step the commands are computed for, s: doStep must use it" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.01"/>
    </ScalarVariable>
    <!-- index 5 -->
    <ScalarVariable name="zenoh.endpoint" valueReference="4" description="zenoh transport: the endpoint the controller listens on (this FMU connects)" causality="parameter" variability="fixed" initial="exact">
      <String start="tcp/127.0.0.1:7447"/>
    </ScalarVariable>
    <!-- index 6 -->
    <ScalarVariable name="zenoh.run" valueReference="5" description="zenoh transport: the run id, the {run} of vsj/{run}/controller/step" causality="parameter" variability="fixed" initial="exact">
      <String start="default"/>
    </ScalarVariable>
    <!-- index 7 -->
    <ScalarVariable name="zenoh.encoding" valueReference="6" description="zenoh transport: bincode or json" causality="parameter" variability="fixed" initial="exact">
      <String start="bincode"/>
    </ScalarVariable>
    <!-- index 8 -->
    <ScalarVariable name="zenoh.timeout_ms" valueReference="7" description="zenoh transport: how long each step waits for the reply, ms" causality="parameter" variability="fixed" initial="exact">
      <Integer start="2000"/>
    </ScalarVariable>
    <!-- index 9 -->
    <ScalarVariable name="zenoh.wait_ms" valueReference="8" description="zenoh transport: how long initialization waits for the controller, ms" causality="parameter" variability="fixed" initial="exact">
      <Integer start="10000"/>
    </ScalarVariable>
    <!-- index 10 -->
    <ScalarVariable name="base.x" valueReference="9" description="the plant's output base.x, m (state.base_x)" causality="input" variability="continuous">
      <Real start="0.0"/>
    </ScalarVariable>
    <!-- index 11 -->
    <ScalarVariable name="base.y" valueReference="10" description="the plant's output base.y, m (state.base_y)" causality="input" variability="continuous">
      <Real start="0.0"/>
    </ScalarVariable>
    <!-- index 12 -->
    <ScalarVariable name="base.theta" valueReference="11" description="the plant's output base.theta, rad (state.base_theta)" causality="input" variability="continuous">
      <Real start="0.0"/>
    </ScalarVariable>
    <!-- index 13 -->
    <ScalarVariable name="base.vx" valueReference="12" description="the plant's output base.vx, m/s (state.base_vx)" causality="input" variability="continuous">
      <Real start="0.0"/>
    </ScalarVariable>
    <!-- index 14 -->
    <ScalarVariable name="base.vy" valueReference="13" description="the plant's output base.vy, m/s (state.base_vy)" causality="input" variability="continuous">
      <Real start="0.0"/>
    </ScalarVariable>
    <!-- index 15 -->
    <ScalarVariable name="base.omega" valueReference="14" description="the plant's output base.omega, rad/s (state.base_omega)" causality="input" variability="continuous">
      <Real start="0.0"/>
    </ScalarVariable>
    <!-- index 16 -->
    <ScalarVariable name="q[1]" valueReference="15" description="the plant's output q[1], rad (state.q)" causality="input" variability="continuous">
      <Real start="0.0"/>
    </ScalarVariable>
    <!-- index 17 -->
    <ScalarVariable name="q[2]" valueReference="16" description="the plant's output q[2], rad (state.q)" causality="input" variability="continuous">
      <Real start="0.0"/>
    </ScalarVariable>
    <!-- index 18 -->
    <ScalarVariable name="qd[1]" valueReference="17" description="the plant's output qd[1], rad/s (state.qd)" causality="input" variability="continuous">
      <Real start="0.0"/>
    </ScalarVariable>
    <!-- index 19 -->
    <ScalarVariable name="qd[2]" valueReference="18" description="the plant's output qd[2], rad/s (state.qd)" causality="input" variability="continuous">
      <Real start="0.0"/>
    </ScalarVariable>
    <!-- index 20 -->
    <ScalarVariable name="theta_d[1]" valueReference="19" description="the plant's output theta_d[1], rad (state.theta_d)" causality="input" variability="continuous">
      <Real start="0.0"/>
    </ScalarVariable>
    <!-- index 21 -->
    <ScalarVariable name="theta_d[2]" valueReference="20" description="the plant's output theta_d[2], rad (state.theta_d)" causality="input" variability="continuous">
      <Real start="0.0"/>
    </ScalarVariable>
    <!-- index 22 -->
    <ScalarVariable name="theta_d_dot[1]" valueReference="21" description="the plant's output theta_d_dot[1], rad/s (state.theta_d_dot)" causality="input" variability="continuous">
      <Real start="0.0"/>
    </ScalarVariable>
    <!-- index 23 -->
    <ScalarVariable name="theta_d_dot[2]" valueReference="22" description="the plant's output theta_d_dot[2], rad/s (state.theta_d_dot)" causality="input" variability="continuous">
      <Real start="0.0"/>
    </ScalarVariable>
    <!-- index 24 -->
    <ScalarVariable name="theta_r[1]" valueReference="23" description="the plant's output theta_r[1], rad (state.theta_r)" causality="input" variability="continuous">
      <Real start="0.0"/>
    </ScalarVariable>
    <!-- index 25 -->
    <ScalarVariable name="theta_r[2]" valueReference="24" description="the plant's output theta_r[2], rad (state.theta_r)" causality="input" variability="continuous">
      <Real start="0.0"/>
    </ScalarVariable>
    <!-- index 26 -->
    <ScalarVariable name="theta_r_dot[1]" valueReference="25" description="the plant's output theta_r_dot[1], rad/s (state.theta_r_dot)" causality="input" variability="continuous">
      <Real start="0.0"/>
    </ScalarVariable>
    <!-- index 27 -->
    <ScalarVariable name="theta_r_dot[2]" valueReference="26" description="the plant's output theta_r_dot[2], rad/s (state.theta_r_dot)" causality="input" variability="continuous">
      <Real start="0.0"/>
    </ScalarVariable>
    <!-- index 28 -->
    <ScalarVariable name="k[1]" valueReference="27" description="the plant's output k[1], N m/rad (state.k)" causality="input" variability="continuous">
      <Real start="0.0"/>
    </ScalarVariable>
    <!-- index 29 -->
    <ScalarVariable name="k[2]" valueReference="28" description="the plant's output k[2], N m/rad (state.k)" causality="input" variability="continuous">
      <Real start="0.0"/>
    </ScalarVariable>
    <!-- index 30 -->
    <ScalarVariable name="deflection[1]" valueReference="29" description="the plant's output deflection[1], rad (state.deflection)" causality="input" variability="continuous">
      <Real start="0.0"/>
    </ScalarVariable>
    <!-- index 31 -->
    <ScalarVariable name="deflection[2]" valueReference="30" description="the plant's output deflection[2], rad (state.deflection)" causality="input" variability="continuous">
      <Real start="0.0"/>
    </ScalarVariable>
    <!-- index 32 -->
    <ScalarVariable name="tau_spring[1]" valueReference="31" description="the plant's output tau_spring[1], N m (state.tau_spring)" causality="input" variability="continuous">
      <Real start="0.0"/>
    </ScalarVariable>
    <!-- index 33 -->
    <ScalarVariable name="tau_spring[2]" valueReference="32" description="the plant's output tau_spring[2], N m (state.tau_spring)" causality="input" variability="continuous">
      <Real start="0.0"/>
    </ScalarVariable>
    <!-- index 34 -->
    <ScalarVariable name="tau_R[1]" valueReference="33" description="the plant's output tau_R[1], N m (state.tau_R)" causality="input" variability="continuous">
      <Real start="0.0"/>
    </ScalarVariable>
    <!-- index 35 -->
    <ScalarVariable name="tau_R[2]" valueReference="34" description="the plant's output tau_R[2], N m (state.tau_R)" causality="input" variability="continuous">
      <Real start="0.0"/>
    </ScalarVariable>
    <!-- index 36 -->
    <ScalarVariable name="ee.x" valueReference="35" description="the plant's output ee.x, m (state.ee_x)" causality="input" variability="continuous">
      <Real start="0.0"/>
    </ScalarVariable>
    <!-- index 37 -->
    <ScalarVariable name="ee.y" valueReference="36" description="the plant's output ee.y, m (state.ee_y)" causality="input" variability="continuous">
      <Real start="0.0"/>
    </ScalarVariable>
    <!-- index 38 -->
    <ScalarVariable name="ee.vx" valueReference="37" description="the plant's output ee.vx, m/s (state.ee_vx)" causality="input" variability="continuous">
      <Real start="0.0"/>
    </ScalarVariable>
    <!-- index 39 -->
    <ScalarVariable name="ee.vy" valueReference="38" description="the plant's output ee.vy, m/s (state.ee_vy)" causality="input" variability="continuous">
      <Real start="0.0"/>
    </ScalarVariable>
    <!-- index 40 -->
    <ScalarVariable name="momentum.Px" valueReference="39" description="the plant's output momentum.Px, N s (state.momentum_px)" causality="input" variability="continuous">
      <Real start="0.0"/>
    </ScalarVariable>
    <!-- index 41 -->
    <ScalarVariable name="momentum.Py" valueReference="40" description="the plant's output momentum.Py, N s (state.momentum_py)" causality="input" variability="continuous">
      <Real start="0.0"/>
    </ScalarVariable>
    <!-- index 42 -->
    <ScalarVariable name="momentum.L" valueReference="41" description="the plant's output momentum.L, N m s (state.momentum_l)" causality="input" variability="continuous">
      <Real start="0.0"/>
    </ScalarVariable>
    <!-- index 43 -->
    <ScalarVariable name="energy" valueReference="42" description="the plant's output energy, J (state.energy)" causality="input" variability="continuous">
      <Real start="0.0"/>
    </ScalarVariable>
    <!-- index 44 -->
    <ScalarVariable name="contact" valueReference="43" description="the plant's output contact: the impact force acts" causality="input" variability="discrete">
      <Boolean start="false"/>
    </ScalarVariable>
    <!-- index 45 -->
    <ScalarVariable name="tau_d[1]" valueReference="44" description="command tau_d, N m: drives the plant's input tau_d[1]" causality="output" variability="continuous">
      <Real/>
    </ScalarVariable>
    <!-- index 46 -->
    <ScalarVariable name="tau_d[2]" valueReference="45" description="command tau_d, N m: drives the plant's input tau_d[2]" causality="output" variability="continuous">
      <Real/>
    </ScalarVariable>
    <!-- index 47 -->
    <ScalarVariable name="brake[1]" valueReference="46" description="command brake: drives the plant's input brake[1]" causality="output" variability="discrete">
      <Boolean/>
    </ScalarVariable>
    <!-- index 48 -->
    <ScalarVariable name="brake[2]" valueReference="47" description="command brake: drives the plant's input brake[2]" causality="output" variability="discrete">
      <Boolean/>
    </ScalarVariable>
    <!-- index 49 -->
    <ScalarVariable name="tau_r[1]" valueReference="48" description="command tau_r, N m: drives the plant's input tau_r[1]" causality="output" variability="continuous">
      <Real/>
    </ScalarVariable>
    <!-- index 50 -->
    <ScalarVariable name="tau_r[2]" valueReference="49" description="command tau_r, N m: drives the plant's input tau_r[2]" causality="output" variability="continuous">
      <Real/>
    </ScalarVariable>
    <!-- index 51 -->
    <ScalarVariable name="k_cmd[1]" valueReference="50" description="command k_cmd, N m/rad: drives the plant's input k_cmd[1]" causality="output" variability="continuous">
      <Real/>
    </ScalarVariable>
    <!-- index 52 -->
    <ScalarVariable name="k_cmd[2]" valueReference="51" description="command k_cmd, N m/rad: drives the plant's input k_cmd[2]" causality="output" variability="continuous">
      <Real/>
    </ScalarVariable>
    <!-- index 53 -->
    <ScalarVariable name="k_desired[1]" valueReference="52" description="command k_desired, N m/rad: for monitoring" causality="output" variability="continuous">
      <Real/>
    </ScalarVariable>
    <!-- index 54 -->
    <ScalarVariable name="k_desired[2]" valueReference="53" description="command k_desired, N m/rad: for monitoring" causality="output" variability="continuous">
      <Real/>
    </ScalarVariable>
    <!-- index 55 -->
    <ScalarVariable name="theta_r_desired[1]" valueReference="54" description="command theta_r_desired, rad: for monitoring" causality="output" variability="continuous">
      <Real/>
    </ScalarVariable>
    <!-- index 56 -->
    <ScalarVariable name="theta_r_desired[2]" valueReference="55" description="command theta_r_desired, rad: for monitoring" causality="output" variability="continuous">
      <Real/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="45" dependencies="10 11 12 13 14 15 16 17 18 19 20 21 22 23 24 25 26 27 28 29 30 31 32 33 34 35 36 37 38 39 40 41 42 43 44"/>
      <Unknown index="46" dependencies="10 11 12 13 14 15 16 17 18 19 20 21 22 23 24 25 26 27 28 29 30 31 32 33 34 35 36 37 38 39 40 41 42 43 44"/>
      <Unknown index="47" dependencies="10 11 12 13 14 15 16 17 18 19 20 21 22 23 24 25 26 27 28 29 30 31 32 33 34 35 36 37 38 39 40 41 42 43 44"/>
      <Unknown index="48" dependencies="10 11 12 13 14 15 16 17 18 19 20 21 22 23 24 25 26 27 28 29 30 31 32 33 34 35 36 37 38 39 40 41 42 43 44"/>
      <Unknown index="49" dependencies="10 11 12 13 14 15 16 17 18 19 20 21 22 23 24 25 26 27 28 29 30 31 32 33 34 35 36 37 38 39 40 41 42 43 44"/>
      <Unknown index="50" dependencies="10 11 12 13 14 15 16 17 18 19 20 21 22 23 24 25 26 27 28 29 30 31 32 33 34 35 36 37 38 39 40 41 42 43 44"/>
      <Unknown index="51" dependencies="10 11 12 13 14 15 16 17 18 19 20 21 22 23 24 25 26 27 28 29 30 31 32 33 34 35 36 37 38 39 40 41 42 43 44"/>
      <Unknown index="52" dependencies="10 11 12 13 14 15 16 17 18 19 20 21 22 23 24 25 26 27 28 29 30 31 32 33 34 35 36 37 38 39 40 41 42 43 44"/>
      <Unknown index="53" dependencies="10 11 12 13 14 15 16 17 18 19 20 21 22 23 24 25 26 27 28 29 30 31 32 33 34 35 36 37 38 39 40 41 42 43 44"/>
      <Unknown index="54" dependencies="10 11 12 13 14 15 16 17 18 19 20 21 22 23 24 25 26 27 28 29 30 31 32 33 34 35 36 37 38 39 40 41 42 43 44"/>
      <Unknown index="55" dependencies="10 11 12 13 14 15 16 17 18 19 20 21 22 23 24 25 26 27 28 29 30 31 32 33 34 35 36 37 38 39 40 41 42 43 44"/>
      <Unknown index="56" dependencies="10 11 12 13 14 15 16 17 18 19 20 21 22 23 24 25 26 27 28 29 30 31 32 33 34 35 36 37 38 39 40 41 42 43 44"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="45"/>
      <Unknown index="46"/>
      <Unknown index="47"/>
      <Unknown index="48"/>
      <Unknown index="49"/>
      <Unknown index="50"/>
      <Unknown index="51"/>
      <Unknown index="52"/>
      <Unknown index="53"/>
      <Unknown index="54"/>
      <Unknown index="55"/>
      <Unknown index="56"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
