<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="CosimErrCrash" guid="{c0517e44-0000-4000-8000-c05e44000002}"
                     description="y = time; fmi2DoStep crashes or hangs from t = at on (test FMU for the master's isolation)"
                     generationTool="tests/errorfmus/cosimerr_builder.py" variableNamingConvention="structured">
  <CoSimulation modelIdentifier="CosimErrCrash" canHandleVariableCommunicationStepSize="true"/>
  <ModelVariables>
    <ScalarVariable name="y" valueReference="0" causality="output" variability="continuous" initial="calculated">
      <Real/>
    </ScalarVariable>
    <ScalarVariable name="mode" valueReference="1" causality="parameter" variability="fixed" initial="exact">
      <Real start="0"/>
    </ScalarVariable>
    <ScalarVariable name="at" valueReference="2" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.5"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="1" dependencies=""/>
    </Outputs>
  </ModelStructure>
</fmiModelDescription>
