<?xml version="1.0" encoding="UTF-8"?>
<!--
  The single source of the FMU's variables (docs/model.md §5). fmu/build.rs reads this file and
  generates the value-reference table, the GUID and the log categories of the library
  from it; scripts/build_fmu.sh packs this very file into the .fmu. Change a variable
  here and the Rust code either follows (start values, units) or fails to build or test until
  a new or renamed parameter is in controller::PARAMETERS (controller/src/params.rs)
  and a new or renamed input or output is mapped in fmu/src/instance.rs.
  Defaults: Osth, Brolin & Happee (2012) Table 2 (time constants, minimum activation),
  Table 3 simulation 27 (gains), the paper's text (5 % extensor co-contraction, balanced
  by the flexor share), calibration targets (M_f 68.8 N m, M_e 38.6 N m).
-->
<fmiModelDescription
  fmiVersion="2.0"
  modelName="NeuromuscularController"
  guid="{5f1b8c2e-4d3a-4e9b-9a61-2c7d0e8f4a13}"
  description="Neuromuscular elbow controller (Osth, Brolin and Happee 2012): delayed PID on the elbow flexion angle, split to flexor and extensor groups with co-contraction, two-stage activation dynamics"
  author="armsim contributors"
  license="MIT OR Apache-2.0"
  version="0.1.0"
  generationTool="armsim (hand-written modelDescription, Rust cdylib)"
  variableNamingConvention="flat"
  numberOfEventIndicators="0">

  <CoSimulation
    modelIdentifier="NeuromuscularController"
    canHandleVariableCommunicationStepSize="true"
    canGetAndSetFMUstate="true"
    canSerializeFMUstate="true"
    canNotUseMemoryManagementFunctions="true"
    canBeInstantiatedOnlyOncePerProcess="false"/>

  <UnitDefinitions>
    <Unit name="1">
      <BaseUnit/>
    </Unit>
    <Unit name="rad">
      <BaseUnit rad="1"/>
      <DisplayUnit name="deg" factor="57.29577951308232"/>
    </Unit>
    <Unit name="s">
      <BaseUnit s="1"/>
      <DisplayUnit name="ms" factor="1000"/>
    </Unit>
    <Unit name="N.m">
      <BaseUnit kg="1" m="2" s="-2"/>
    </Unit>
    <Unit name="N.m/rad">
      <BaseUnit kg="1" m="2" s="-2" rad="-1"/>
    </Unit>
    <Unit name="N.m/(rad.s)">
      <BaseUnit kg="1" m="2" s="-3" rad="-1"/>
    </Unit>
    <Unit name="N.m.s/rad">
      <BaseUnit kg="1" m="2" s="-1" rad="-1"/>
    </Unit>
  </UnitDefinitions>

  <LogCategories>
    <Category name="logStatusError" description="Errors (every fmi2Error and fmi2Fatal with its reason). Always reported when the master gives a logger, whatever fmi2SetDebugLogging says."/>
    <Category name="logStatusDiscard" description="Queries the FMU cannot answer (fmi2Discard, e.g. a status kind it does not provide); the instance stays usable. Always reported when the master gives a logger, whatever fmi2SetDebugLogging says."/>
    <Category name="logCalls" description="A trace line for every FMI function call with its arguments."/>
    <Category name="logEvents" description="Changes of the FMU's state machine: initialization, termination, reset, FMU state restored or deserialized."/>
  </LogCategories>

  <DefaultExperiment startTime="0" stopTime="2" stepSize="0.001"/>

  <ModelVariables>
    <!-- 1 -->
    <ScalarVariable name="elbow_angle" valueReference="0" causality="input" variability="continuous"
      description="Measured elbow flexion angle y (0 = full extension, flexion positive), sampled by the master at each communication point">
      <Real unit="rad" displayUnit="deg" start="1.53588974175501"/>
    </ScalarVariable>
    <!-- 2 -->
    <ScalarVariable name="elbow_angle_reference" valueReference="1" causality="input" variability="continuous"
      description="Reference elbow flexion angle r that the controller holds (default: the initial posture, 88 deg)">
      <Real unit="rad" displayUnit="deg" start="1.53588974175501"/>
    </ScalarVariable>
    <!-- 3 -->
    <ScalarVariable name="flexor_activation" valueReference="2" causality="output" variability="continuous"
      description="Active state N_a,f of the flexor group, in [a_min, 1]; apply to every flexor muscle element">
      <Real unit="1"/>
    </ScalarVariable>
    <!-- 4 -->
    <ScalarVariable name="extensor_activation" valueReference="3" causality="output" variability="continuous"
      description="Active state N_a,e of the extensor group, in [a_min, 1]; apply to every extensor muscle element">
      <Real unit="1"/>
    </ScalarVariable>
    <!-- 5 -->
    <ScalarVariable name="moment_demand" valueReference="4" causality="output" variability="continuous"
      description="Diagnostic: PID output u, the desired elbow moment (positive flexes)">
      <Real unit="N.m"/>
    </ScalarVariable>
    <!-- 6 -->
    <ScalarVariable name="flexor_excitation" valueReference="5" causality="output" variability="continuous"
      description="Diagnostic: excitation m_f of the flexor group (split of u plus the co-contraction baseline c_f), the input of its activation dynamics, before saturation to [a_min, 1]">
      <Real unit="1"/>
    </ScalarVariable>
    <!-- 7 -->
    <ScalarVariable name="extensor_excitation" valueReference="6" causality="output" variability="continuous"
      description="Diagnostic: excitation m_e of the extensor group (split of u plus the co-contraction baseline c_e), the input of its activation dynamics, before saturation to [a_min, 1]">
      <Real unit="1"/>
    </ScalarVariable>
    <!-- 8 -->
    <ScalarVariable name="delayed_elbow_angle" valueReference="7" causality="output" variability="continuous"
      description="Diagnostic: delayed elbow angle y_d(t) = y(t - t_de) that the PID sees">
      <Real unit="rad" displayUnit="deg"/>
    </ScalarVariable>
    <!-- 9 -->
    <ScalarVariable name="kp" valueReference="100" causality="parameter" variability="tunable" initial="exact"
      description="Proportional gain k_p (Table 3, simulation 27); may be changed between communication steps">
      <Real unit="N.m/rad" start="34"/>
    </ScalarVariable>
    <!-- 10 -->
    <ScalarVariable name="ki" valueReference="101" causality="parameter" variability="tunable" initial="exact"
      description="Integral gain k_i (Table 3, simulation 27); may be changed between communication steps">
      <Real unit="N.m/(rad.s)" start="97"/>
    </ScalarVariable>
    <!-- 11 -->
    <ScalarVariable name="kd" valueReference="102" causality="parameter" variability="tunable" initial="exact"
      description="Derivative gain k_d (Table 3, simulation 27); may be changed between communication steps">
      <Real unit="N.m.s/rad" start="1.5"/>
    </ScalarVariable>
    <!-- 12 -->
    <ScalarVariable name="t_f" valueReference="103" causality="parameter" variability="fixed" initial="exact"
      description="Time constant T_f of the low-pass filter on the derivative term (Table 2: 4.4 ms)">
      <Real unit="s" displayUnit="ms" start="0.0044"/>
    </ScalarVariable>
    <!-- 13 -->
    <ScalarVariable name="t_de" valueReference="104" causality="parameter" variability="fixed" initial="exact"
      description="Neural delay T_de of the angle feedback (Table 2: 34 ms)">
      <Real unit="s" displayUnit="ms" start="0.034"/>
    </ScalarVariable>
    <!-- 14 -->
    <ScalarVariable name="t_ne" valueReference="105" causality="parameter" variability="fixed" initial="exact"
      description="Time constant T_ne of the neural excitation stage (Table 2: 35 ms)">
      <Real unit="s" displayUnit="ms" start="0.035"/>
    </ScalarVariable>
    <!-- 15 -->
    <ScalarVariable name="t_naa" valueReference="106" causality="parameter" variability="fixed" initial="exact"
      description="Time constant T_naa of the active state while activating, N_e &gt; N_a (Table 2: 5 ms)">
      <Real unit="s" displayUnit="ms" start="0.005"/>
    </ScalarVariable>
    <!-- 16 -->
    <ScalarVariable name="t_nad" valueReference="107" causality="parameter" variability="fixed" initial="exact"
      description="Time constant T_nad of the active state while deactivating (Table 2: 30 ms)">
      <Real unit="s" displayUnit="ms" start="0.03"/>
    </ScalarVariable>
    <!-- 17 -->
    <ScalarVariable name="M_f" valueReference="108" causality="parameter" variability="fixed" initial="exact"
      description="Summed maximum isometric flexion moment of the muscle model, used to normalise u (calibration target: 68.8 N m at 100 deg)">
      <Real unit="N.m" start="68.8"/>
    </ScalarVariable>
    <!-- 18 -->
    <ScalarVariable name="M_e" valueReference="109" causality="parameter" variability="fixed" initial="exact"
      description="Summed maximum isometric extension moment of the muscle model, used to normalise u (calibration target: 38.6 N m at 90 deg)">
      <Real unit="N.m" start="38.6"/>
    </ScalarVariable>
    <!-- 19 -->
    <ScalarVariable name="c_f" valueReference="110" causality="parameter" variability="fixed" initial="exact"
      description="Flexor co-contraction baseline added to the flexor excitation; default balances the extensor baseline at the initial angle: c_e*M_e/M_f (paper: about 2.9 %)">
      <Real unit="1" start="0.02805232558139535"/>
    </ScalarVariable>
    <!-- 20 -->
    <ScalarVariable name="c_e" valueReference="111" causality="parameter" variability="fixed" initial="exact"
      description="Extensor co-contraction baseline added to the extensor excitation (paper text: 5 % of full activation)">
      <Real unit="1" start="0.05"/>
    </ScalarVariable>
    <!-- 21 -->
    <ScalarVariable name="a_min" valueReference="112" causality="parameter" variability="fixed" initial="exact"
      description="Minimum excitation and activation of both groups (Table 2: 0.005)">
      <Real unit="1" start="0.005"/>
    </ScalarVariable>
    <!-- 22 -->
    <ScalarVariable name="max_internal_step" valueReference="113" causality="parameter" variability="fixed" initial="exact"
      description="Largest piece into which the controller cuts a stretch where an activation switches time constant or meets a bound (refined twice more by 10); elsewhere a step is integrated exactly">
      <Real unit="s" displayUnit="ms" start="0.0001"/>
    </ScalarVariable>
  </ModelVariables>

  <ModelStructure>
    <!-- No direct feedthrough: the neural delay and the activation filters sit between the
         inputs and every output, and the outputs are computed in fmi2DoStep only. -->
    <Outputs>
      <Unknown index="3" dependencies=""/>
      <Unknown index="4" dependencies=""/>
      <Unknown index="5" dependencies=""/>
      <Unknown index="6" dependencies=""/>
      <Unknown index="7" dependencies=""/>
      <Unknown index="8" dependencies=""/>
    </Outputs>
    <!-- Initial values of the outputs are computed at initialization from the start values
         (the delayed angle starts at the first received elbow angle); dependencies are left
         out, which declares the conservative "depends on all inputs and parameters". -->
    <InitialUnknowns>
      <Unknown index="3"/>
      <Unknown index="4"/>
      <Unknown index="5"/>
      <Unknown index="6"/>
      <Unknown index="7"/>
      <Unknown index="8"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
