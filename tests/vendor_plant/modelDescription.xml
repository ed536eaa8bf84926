<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription
  fmiVersion="2.0"
  modelName="VendorCart"
  guid="{5f0c6a52-2b7e-4a61-9d0e-3c1a2b4d5e6f}"
  description="Vendor-style cart with hanging pendulum (eq. 1 of Chen et al. 2025) in mm and degrees, Model Exchange only"
  generationTool="cartpendulum-cosim tests/vendor_plant"
  variableNamingConvention="structured"
  numberOfEventIndicators="0">

  <ModelExchange
    modelIdentifier="VendorCart"
    canNotUseMemoryManagementFunctions="false"
    canGetAndSetFMUstate="false"
    canSerializeFMUstate="false"
    providesDirectionalDerivative="false"
    completedIntegratorStepNotNeeded="true">
    <SourceFiles>
      <File name="vendor_cart.c"/>
    </SourceFiles>
  </ModelExchange>

  <UnitDefinitions>
    <Unit name="mm"><BaseUnit m="1" factor="0.001"/></Unit>
    <Unit name="deg"><BaseUnit rad="1" factor="0.017453292519943295"/></Unit>
    <Unit name="mm/s"><BaseUnit m="1" s="-1" factor="0.001"/></Unit>
    <Unit name="deg/s"><BaseUnit rad="1" s="-1" factor="0.017453292519943295"/></Unit>
    <Unit name="mm/s2"><BaseUnit m="1" s="-2" factor="0.001"/></Unit>
    <Unit name="deg/s2"><BaseUnit rad="1" s="-2" factor="0.017453292519943295"/></Unit>
    <Unit name="N"><BaseUnit kg="1" m="1" s="-2"/></Unit>
    <Unit name="N.mm"><BaseUnit kg="1" m="2" s="-2" factor="0.001"/></Unit>
    <Unit name="kg"><BaseUnit kg="1"/></Unit>
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="kg.m2"><BaseUnit kg="1" m="2"/></Unit>
    <Unit name="N.s/m"><BaseUnit kg="1" s="-1"/></Unit>
    <Unit name="N.m.s/rad"><BaseUnit kg="1" m="2" s="-1" rad="-1"/></Unit>
    <Unit name="m/s2"><BaseUnit m="1" s="-2"/></Unit>
  </UnitDefinitions>

  <DefaultExperiment startTime="0" stopTime="10" stepSize="0.001"/>

  <ModelVariables>
    <!-- 1 --><ScalarVariable name="x_mm" valueReference="0" causality="output" variability="continuous" initial="exact" description="Carriage position">
      <Real unit="mm" start="0"/></ScalarVariable>
    <!-- 2 --><ScalarVariable name="phi_deg" valueReference="1" causality="output" variability="continuous" initial="exact" description="Load swing angle, 0 = hanging down">
      <Real unit="deg" start="0"/></ScalarVariable>
    <!-- 3 --><ScalarVariable name="v_mm_s" valueReference="2" causality="output" variability="continuous" initial="exact" description="Carriage velocity">
      <Real unit="mm/s" start="0"/></ScalarVariable>
    <!-- 4 --><ScalarVariable name="omega_deg_s" valueReference="3" causality="output" variability="continuous" initial="exact" description="Load swing rate">
      <Real unit="deg/s" start="0"/></ScalarVariable>
    <!-- 5 --><ScalarVariable name="der(x_mm)" valueReference="4" causality="local" variability="continuous" initial="calculated">
      <Real unit="mm/s" derivative="1"/></ScalarVariable>
    <!-- 6 --><ScalarVariable name="der(phi_deg)" valueReference="5" causality="local" variability="continuous" initial="calculated">
      <Real unit="deg/s" derivative="2"/></ScalarVariable>
    <!-- 7 --><ScalarVariable name="der(v_mm_s)" valueReference="6" causality="local" variability="continuous" initial="calculated">
      <Real unit="mm/s2" derivative="3"/></ScalarVariable>
    <!-- 8 --><ScalarVariable name="der(omega_deg_s)" valueReference="7" causality="local" variability="continuous" initial="calculated">
      <Real unit="deg/s2" derivative="4"/></ScalarVariable>
    <!-- 9 --><ScalarVariable name="F_motor" valueReference="8" causality="input" variability="continuous" description="Drive force on the carriage">
      <Real unit="N" start="0"/></ScalarVariable>
    <!-- 10 --><ScalarVariable name="F_load" valueReference="9" causality="input" variability="continuous" description="External force on the carriage">
      <Real unit="N" start="0"/></ScalarVariable>
    <!-- 11 --><ScalarVariable name="M_load" valueReference="10" causality="input" variability="continuous" description="External torque on the load">
      <Real unit="N.mm" start="0"/></ScalarVariable>
    <!-- 12 --><ScalarVariable name="m_cart" valueReference="20" causality="parameter" variability="fixed" description="Carriage mass">
      <Real unit="kg" start="18.04"/></ScalarVariable>
    <!-- 13 --><ScalarVariable name="m_pole" valueReference="21" causality="parameter" variability="fixed" description="Load mass">
      <Real unit="kg" start="4.06"/></ScalarVariable>
    <!-- 14 --><ScalarVariable name="l_com" valueReference="22" causality="parameter" variability="fixed" description="Pivot to load centre of gravity">
      <Real unit="m" start="0.2"/></ScalarVariable>
    <!-- 15 --><ScalarVariable name="J_pole" valueReference="23" causality="parameter" variability="fixed" description="Load inertia about its centre of gravity">
      <Real unit="kg.m2" start="0.14"/></ScalarVariable>
    <!-- 16 --><ScalarVariable name="b_cart" valueReference="24" causality="parameter" variability="fixed" description="Carriage viscous friction">
      <Real unit="N.s/m" start="44.84"/></ScalarVariable>
    <!-- 17 --><ScalarVariable name="b_pole" valueReference="25" causality="parameter" variability="fixed" description="Pivot viscous friction">
      <Real unit="N.m.s/rad" start="0.0015"/></ScalarVariable>
    <!-- 18 --><ScalarVariable name="g_acc" valueReference="26" causality="parameter" variability="fixed" description="Gravitational acceleration">
      <Real unit="m/s2" start="9.81"/></ScalarVariable>
  </ModelVariables>

  <ModelStructure>
    <Outputs>
      <Unknown index="1" dependencies="1"/>
      <Unknown index="2" dependencies="2"/>
      <Unknown index="3" dependencies="3"/>
      <Unknown index="4" dependencies="4"/>
    </Outputs>
    <Derivatives>
      <Unknown index="5"/>
      <Unknown index="6"/>
      <Unknown index="7"/>
      <Unknown index="8"/>
    </Derivatives>
    <InitialUnknowns>
      <Unknown index="5"/>
      <Unknown index="6"/>
      <Unknown index="7"/>
      <Unknown index="8"/>
    </InitialUnknowns>
  </ModelStructure>

</fmiModelDescription>
