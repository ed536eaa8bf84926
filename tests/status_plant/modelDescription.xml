<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="StatusPlant" guid="{8d2b7c1e-5a34-4f0b-9e61-2c7d9a0b3f15}"
  description="Double integrator that returns a chosen FMI status (tests/test_fmi_status.py)"
  generationTool="cartpendulum-cosim tests/status_plant" variableNamingConvention="flat" numberOfEventIndicators="0">
  <CoSimulation modelIdentifier="StatusPlant" canHandleVariableCommunicationStepSize="true"/>
  <ModelVariables>
    <ScalarVariable name="d" valueReference="0" causality="output" variability="continuous" initial="exact"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="theta" valueReference="1" causality="output" variability="continuous" initial="exact"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="d_dot" valueReference="2" causality="output" variability="continuous" initial="exact"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="theta_dot" valueReference="3" causality="output" variability="continuous" initial="exact"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="u" valueReference="4" causality="input" variability="continuous"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="F_dist" valueReference="5" causality="input" variability="continuous"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="tau_dist" valueReference="6" causality="input" variability="continuous"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="mode" valueReference="10" causality="parameter" variability="fixed"><Integer start="0"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="1" dependencies=""/>
      <Unknown index="2" dependencies=""/>
      <Unknown index="3" dependencies=""/>
      <Unknown index="4" dependencies=""/>
    </Outputs>
  </ModelStructure>
</fmiModelDescription>
