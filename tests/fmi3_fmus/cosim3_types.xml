<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="Cosim3Types" instantiationToken="{c0517e44-0000-4000-8000-c05e44000301}"
  description="FMI 3.0 test FMU: arrays with a structural dimension, every value type, terminate request, FMU state"
  generationTool="tests/fmi3" variableNamingConvention="structured">
  <ModelExchange modelIdentifier="Cosim3Types" canGetAndSetFMUState="true" canSerializeFMUState="true"/>
  <CoSimulation modelIdentifier="Cosim3Types" canGetAndSetFMUState="true" canSerializeFMUState="true"
    canHandleVariableCommunicationStepSize="true"/>
  <UnitDefinitions>
    <Unit name="m"><BaseUnit m="1"/><DisplayUnit name="mm" factor="1000"/></Unit>
    <Unit name="1/s"><BaseUnit s="-1"/></Unit>
  </UnitDefinitions>
  <LogCategories>
    <Category name="logStatusError" description="Error messages"/>
  </LogCategories>
  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.1"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <UInt64 name="n" valueReference="1" causality="structuralParameter" variability="fixed" start="3" min="0" max="8"/>
    <Float64 name="u" valueReference="2" causality="input" unit="m" start="1 2 3"><Dimension valueReference="1"/></Float64>
    <Float64 name="x" valueReference="3" causality="local" unit="m" initial="exact" start="0 0 0"><Dimension valueReference="1"/></Float64>
    <Float64 name="der(x)" valueReference="4" causality="local" derivative="3"><Dimension valueReference="1"/></Float64>
    <Float64 name="y" valueReference="5" causality="output" unit="m" displayUnit="mm"><Dimension valueReference="1"/></Float64>
    <Float64 name="a" valueReference="6" causality="parameter" variability="fixed" unit="1/s" start="1"/>
    <Float64 name="d" valueReference="7" causality="parameter" variability="fixed" start="0.5"/>
    <Float64 name="K" valueReference="8" causality="parameter" variability="fixed" start="1 2 3 4"><Dimension start="2"/><Dimension start="2"/></Float64>
    <Float64 name="M" valueReference="9" causality="output"><Dimension start="2"/><Dimension start="2"/></Float64>
    <Int32 name="count" valueReference="10" causality="output" variability="discrete"/>
    <Boolean name="positive" valueReference="11" causality="output" variability="discrete"/>
    <Float32 name="f32_in" valueReference="12" causality="input" variability="discrete" start="0.25"/>
    <Float32 name="f32_out" valueReference="13" causality="output"/>
    <Float64 name="t_stop" valueReference="14" causality="parameter" variability="fixed" start="-1"/>
    <Int8 name="in_Int8" valueReference="15" causality="input" start="0"/>
    <UInt8 name="in_UInt8" valueReference="16" causality="input" start="0"/>
    <Int16 name="in_Int16" valueReference="17" causality="input" start="0"/>
    <UInt16 name="in_UInt16" valueReference="18" causality="input" start="0"/>
    <UInt32 name="in_UInt32" valueReference="19" causality="input" start="0"/>
    <Int64 name="in_Int64" valueReference="20" causality="input" start="0"/>
    <UInt64 name="in_UInt64" valueReference="21" causality="input" start="0"/>
    <Int8 name="out_Int8" valueReference="22" causality="output" variability="discrete"/>
    <UInt8 name="out_UInt8" valueReference="23" causality="output" variability="discrete"/>
    <Int16 name="out_Int16" valueReference="24" causality="output" variability="discrete"/>
    <UInt16 name="out_UInt16" valueReference="25" causality="output" variability="discrete"/>
    <UInt32 name="out_UInt32" valueReference="26" causality="output" variability="discrete"/>
    <Int64 name="out_Int64" valueReference="27" causality="output" variability="discrete"/>
    <UInt64 name="out_UInt64" valueReference="28" causality="output" variability="discrete"/>
    <String name="label" valueReference="29" causality="parameter" variability="fixed"><Start value="c"/></String>
    <String name="text" valueReference="30" causality="output" variability="discrete"/>
    <Binary name="blob_in" valueReference="31" causality="input"><Start value="0102"/></Binary>
    <Binary name="blob_out" valueReference="32" causality="output" variability="discrete"/>
    <Boolean name="flag_in" valueReference="33" causality="input" start="false"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="5" dependencies="2 3"/>
    <Output valueReference="9" dependencies=""/>
    <Output valueReference="10" dependencies=""/>
    <Output valueReference="11" dependencies="33"/>
    <Output valueReference="13" dependencies="12"/>
    <Output valueReference="22" dependencies="15"/>
    <Output valueReference="23" dependencies="16"/>
    <Output valueReference="24" dependencies="17"/>
    <Output valueReference="25" dependencies="18"/>
    <Output valueReference="26" dependencies="19"/>
    <Output valueReference="27" dependencies="20"/>
    <Output valueReference="28" dependencies="21"/>
    <Output valueReference="30" dependencies=""/>
    <Output valueReference="32" dependencies="31"/>
    <ContinuousStateDerivative valueReference="4" dependencies="2 3"/>
    <InitialUnknown valueReference="5" dependencies="2 3"/>
    <InitialUnknown valueReference="9" dependencies=""/>
    <InitialUnknown valueReference="10" dependencies=""/>
    <InitialUnknown valueReference="11" dependencies="33"/>
    <InitialUnknown valueReference="13" dependencies="12"/>
    <InitialUnknown valueReference="22" dependencies="15"/>
    <InitialUnknown valueReference="23" dependencies="16"/>
    <InitialUnknown valueReference="24" dependencies="17"/>
    <InitialUnknown valueReference="25" dependencies="18"/>
    <InitialUnknown valueReference="26" dependencies="19"/>
    <InitialUnknown valueReference="27" dependencies="20"/>
    <InitialUnknown valueReference="28" dependencies="21"/>
    <InitialUnknown valueReference="30" dependencies=""/>
    <InitialUnknown valueReference="32" dependencies="31"/>
    <InitialUnknown valueReference="4" dependencies="2 3"/>
  </ModelStructure>
</fmiModelDescription>
