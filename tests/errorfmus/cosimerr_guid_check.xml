<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="CosimErrGuidCheck" guid="{c0517e44-0000-4000-8000-c05e44000001}"
                     description="y = time; fmi2Instantiate checks the GUID (test FMU for the master's error handling)"
                     generationTool="tests/errorfmus/cosimerr_builder.py" variableNamingConvention="structured">
  <CoSimulation modelIdentifier="CosimErrGuidCheck" canHandleVariableCommunicationStepSize="true"/>
  <ModelVariables>
    <ScalarVariable name="y" valueReference="0" causality="output" variability="continuous" initial="calculated">
      <Real/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="1" dependencies=""/>
    </Outputs>
  </ModelStructure>
</fmiModelDescription>
