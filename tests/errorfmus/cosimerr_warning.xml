<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="CosimErrWarning" guid="{c0517e44-0000-4000-8000-c05e44000003}"
                     description="y = time; fmi2DoStep and fmi2GetReal return fmi2Warning, silently, from t = at on (test FMU)"
                     generationTool="tests/errorfmus/cosimerr_builder.py" variableNamingConvention="structured">
  <CoSimulation modelIdentifier="CosimErrWarning" canHandleVariableCommunicationStepSize="true"/>
  <ModelVariables>
    <ScalarVariable name="y" valueReference="0" causality="output" variability="continuous" initial="calculated">
      <Real/>
    </ScalarVariable>
    <ScalarVariable name="at" valueReference="1" causality="parameter" variability="fixed" initial="exact">
      <Real start="0.5"/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="1" dependencies=""/>
    </Outputs>
  </ModelStructure>
</fmiModelDescription>
